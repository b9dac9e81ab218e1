#!/usr/bin/env python3
"""An asset library watermarked on a Dask cluster: one task per file, one key and payload per
file (one buyer each), the rows gathered as a table, with files per second for 1 worker and
for 2 workers, and every output checked byte for byte against a sequential run.

The library is not a scheduler: Dask is. Each worker process loads the C library on its first
task; tasks are `spectralmark.files.embed_file` / `detect_file`, plain functions of paths that
return a dict. On a real cluster, pass the scheduler's address instead of the local cluster:
`Client("tcp://scheduler:8786")` (the files must then be on storage every worker sees).

    pip install ./python "dask[distributed]"
    python3 examples/python/dask_batch.py [--files 20] [--mesh data/meshes/spot.obj]

Exits 1 if an output differs from the sequential run or a payload does not read back.
"""

import argparse
import os
import shutil
import sys
import tempfile
import time

from dask.distributed import Client, LocalCluster

from spectralmark import files

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# Small and fast: the spectral method with 24 patches and 16 raw bits (the Python tests'
# setting); drop PARAMS to use the library's default method and check value.
PARAMS = {"method": "spectral", "patches": 24}
BITS = 16


def run(client, jobs, out_dir):
    """Embeds every job as a task, then detects each output with its own key; the rows."""
    t0 = time.perf_counter()
    embedded = client.gather([
        client.submit(files.embed_file, src, os.path.join(out_dir, os.path.basename(src)),
                      key, payload, pure=False, **PARAMS)
        for src, key, payload in jobs])
    read = client.gather([
        client.submit(files.detect_file, r["output"], key, BITS, pure=False, **PARAMS)
        for r, (_, key, _) in zip(embedded, jobs)])
    return embedded, read, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--files", type=int, default=20)
    ap.add_argument("--mesh", default=os.path.join(ROOT, "data", "meshes", "spot.obj"))
    args = ap.parse_args()
    work = tempfile.mkdtemp(prefix="sm-dask-")
    try:
        jobs = []
        for i in range(args.files):
            src = os.path.join(work, f"asset{i:03d}.obj")
            shutil.copyfile(args.mesh, src)
            jobs.append((src, f"buyer {i}", "%04x" % ((0x9E37 * (i + 1)) & 0xFFFF)))
        os.mkdir(os.path.join(work, "sequential"))
        t0 = time.perf_counter()
        sequential = [files.embed_file(s, os.path.join(work, "sequential", os.path.basename(s)),
                                       k, p, **PARAMS) for s, k, p in jobs]
        for r, (_, key, _) in zip(sequential, jobs):
            files.detect_file(r["output"], key, BITS, **PARAMS)
        seq_rate = len(jobs) / (time.perf_counter() - t0)
        print(f"sequential (this process): {seq_rate:.1f} files/s (embed + detect)")
        ok = True
        for workers in (1, 2):
            out = os.path.join(work, f"dask{workers}")
            os.mkdir(out)
            with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                              dashboard_address=None) as cluster, Client(cluster) as client:
                client.submit(files.read_obj, jobs[0][0]).result()  # workers started
                embedded, read, seconds = run(client, jobs, out)
            table = files.table([dict(e, payload_read=d["payload"], verdict=d["verdict"])
                                 for e, d in zip(embedded, read)])
            rows = table.to_dict("records") if hasattr(table, "to_dict") else table
            same = 0
            for row, seq, (_, _, payload) in zip(rows, sequential, jobs):
                with open(row["output"], "rb") as a, open(seq["output"], "rb") as b:
                    same += a.read() == b.read()
                ok &= row["ok"] and row["payload_read"] == payload
            ok &= same == len(jobs)
            print(f"{workers} worker(s): {len(jobs) / seconds:.1f} files/s (embed + detect), "
                  f"{same}/{len(jobs)} outputs byte-identical to the sequential run, "
                  f"{len({r['pid'] for r in rows})} worker process(es) used")
        print("first rows:")
        for r in rows[:3]:
            print(" ", {k: r[k] for k in ("input", "ok", "method", "payload_read", "verdict")})
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if not ok:
        print("FAILED: an output differs or a payload did not read back", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
