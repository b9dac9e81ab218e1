"""The package inside a local Dask cluster (issue 24, part 4): 2 worker processes, one task per
file, the rows gathered as a table; every output byte-identical to a sequential run, every
payload read back, one bad file reported without stopping the others."""

import shutil

import pytest

from conftest import FAST, mesh_path

distributed = pytest.importorskip("dask.distributed")

from spectralmark import files  # noqa: E402

FILES = 20


@pytest.fixture(scope="module")
def cluster():
    # Processes, not threads: each worker loads the C library itself, as on other machines.
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as c, distributed.Client(c) as client:
        yield client


def rows(tmp_path):
    """20 copies of two small bundled meshes, each with its own key and 16-bit payload."""
    out = []
    for i in range(FILES):
        src = tmp_path / f"in{i:02d}.obj"
        shutil.copyfile(mesh_path("spot.obj" if i % 2 else "cow.obj"), src)
        out.append((str(src), f"buyer {i}", "%04x" % ((0x9e37 * (i + 1)) & 0xFFFF)))
    return out


def test_dask_matches_sequential(tmp_path, cluster):
    jobs = rows(tmp_path)
    (tmp_path / "seq").mkdir()
    (tmp_path / "dask").mkdir()
    out = lambda d, src: str(tmp_path / d / src.rsplit("/", 1)[1])  # noqa: E731
    sequential = [files.embed_file(s, out("seq", s), k, p, **FAST) for s, k, p in jobs]
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nf 1 2 3\n")  # a face that refers to missing vertices
    futures = [cluster.submit(files.embed_file, s, out("dask", s), k, p, pure=False, **FAST)
               for s, k, p in jobs + [(str(bad), "k", "abcd")]]
    gathered = cluster.gather(futures)
    assert len(gathered) == FILES + 1
    *marked, broken = gathered
    assert not broken["ok"] and "bad face" in broken["error"]
    assert not (tmp_path / "dask" / "bad.obj").exists()  # no partial output
    for (src, key, payload), a, b in zip(jobs, sequential, marked):
        assert a["ok"] and b["ok"], (a["error"], b["error"])
        with open(a["output"], "rb") as fa, open(b["output"], "rb") as fb:
            assert fa.read() == fb.read(), src  # byte-identical to the sequential run
        assert (a["method"], a["min_margin"]) == (b["method"], b["min_margin"])
    # Detection as tasks too: each file's own key reads its own payload, as sequentially.
    found = cluster.gather([cluster.submit(files.detect_file, r["output"], k, 16, pure=False,
                                           **FAST) for r, (_, k, _) in zip(marked, jobs)])
    table = files.table(found)
    records = table.to_dict("records") if hasattr(table, "to_dict") else table
    for r, (src, key, payload) in zip(records, jobs):
        assert r["ok"], r["error"]
        assert r["payload"] == payload
        seq = files.detect_file(r["input"].replace("/dask/", "/seq/"), key, 16, **FAST)
        assert (seq["payload"], seq["verdict"]) == (r["payload"], r["verdict"])
