"""Mesh files as tasks: one call per file, for an existing task engine (Dask, a process pool).

Each function takes paths and plain values and returns a plain ``dict`` (one row of a results
table), so that a task engine can ship it to a worker process and gather the rows: every
worker loads the C library itself on its first call (:func:`spectralmark._lib.load`). Nothing
here schedules: ``dask.distributed`` does (``examples/python/dask_batch.py``)::

    from dask.distributed import Client, LocalCluster
    from spectralmark import files
    with LocalCluster(n_workers=2, threads_per_worker=1) as cluster, Client(cluster) as client:
        futures = [client.submit(files.embed_file, src, dst, key, payload, pure=False)
                   for src, dst, key, payload in rows]
        table = files.table(client.gather(futures))   # a pandas DataFrame if pandas is there

Files are OBJ with positions and faces (``v`` and ``f`` lines; polygons are fanned for the
analysis); the output is an OBJ of the moved positions and the same triangles, written to a
temporary file beside it and renamed into place, so that a killed task leaves no partial
output. The same input, key and payload give the same bytes on any worker and with any
number of workers (the library is bit-reproducible whatever the thread count).
"""

import os
import tempfile
import time
from typing import Any, Dict, List, Optional

import numpy as np

from ._core import detect, embed_with_report


def read_obj(path: str):
    """(n, 3) float64 positions and (m, 3) uint32 triangles of an OBJ file; polygons fanned,
    negative (relative) indices resolved, texture and normal indices ignored."""
    vertices: List[List[float]] = []
    faces: List[tuple] = []
    with open(path) as f:
        for n, line in enumerate(f, 1):
            t = line.split()
            if not t:
                continue
            if t[0] == "v":
                if len(t) < 4:
                    raise ValueError(f"{path}:{n}: bad vertex line")
                vertices.append([float(x) for x in t[1:4]])
            elif t[0] == "f":
                i = [int(x.split("/")[0]) for x in t[1:]]
                i = [k - 1 if k > 0 else len(vertices) + k for k in i]
                if len(i) < 3 or min(i) < 0 or max(i) >= len(vertices):
                    raise ValueError(f"{path}:{n}: bad face line")
                faces += [(i[0], i[k], i[k + 1]) for k in range(1, len(i) - 1)]
    return (np.array(vertices, dtype=np.float64).reshape(-1, 3),
            np.array(faces, dtype=np.uint32).reshape(-1, 3))


def write_obj(path: str, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Writes an OBJ atomically: a temporary file in the same directory, renamed over
    ``path`` once complete. Coordinates are written with ``repr`` (the shortest text that
    reads back as the same float64)."""
    lines = ["v %r %r %r\n" % (float(x), float(y), float(z)) for x, y, z in vertices]
    lines += ["f %d %d %d\n" % (a + 1, b + 1, c + 1) for a, b, c in faces]
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".sm-", suffix=".obj.tmp", dir=d)
    try:
        with os.fdopen(fd, "w") as f:
            f.writelines(lines)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def embed_file(input: str, output: str, key: str, payload: str,
               method: Optional[str] = None, **params: Any) -> Dict[str, Any]:
    """Embeds ``payload`` (hex) into the OBJ ``input`` with ``key`` and writes ``output``.

    Returns a row: ``input``, ``output``, ``ok``, ``error`` (the message when not ok: a bad
    file is reported, not raised, so that one bad file never stops the others), ``method``,
    ``min_margin``, ``seconds``, ``pid`` (the worker process that ran it)."""
    t0 = time.perf_counter()
    row: Dict[str, Any] = {"input": input, "output": output, "ok": False, "error": None,
                           "method": None, "min_margin": None, "seconds": None,
                           "pid": os.getpid()}
    try:
        v, f = read_obj(input)
        if method is not None:
            params = dict(params, method=method)
        r = embed_with_report(v, f, key.encode(), payload, **params)
        write_obj(output, r.vertices, f)
        row.update(ok=True, method=r.method, min_margin=float(r.report.min_margin))
    except Exception as e:  # reported per row: the others go on
        row["error"] = f"{type(e).__name__}: {e}"
    row["seconds"] = time.perf_counter() - t0
    return row


def detect_file(input: str, key: str, bits: Optional[int] = None,
                method: Optional[str] = None, **params: Any) -> Dict[str, Any]:
    """Blind detection of ``key``'s mark in the OBJ ``input``: a row with ``input``, ``ok``,
    ``error``, ``found``, ``payload`` (hex), ``verdict``, ``method``, ``p_false``,
    ``seconds``, ``pid``."""
    t0 = time.perf_counter()
    row: Dict[str, Any] = {"input": input, "ok": False, "error": None, "found": None,
                           "payload": None, "verdict": None, "method": None,
                           "p_false": None, "seconds": None, "pid": os.getpid()}
    try:
        v, f = read_obj(input)
        if method is not None:
            params = dict(params, method=method)
        d = detect(v, f, key.encode(), bits, **params)
        row.update(ok=True, found=bool(d.found), payload=d.payload, verdict=d.verdict,
                   method=d.method, p_false=float(d.p_false))
    except Exception as e:
        row["error"] = f"{type(e).__name__}: {e}"
    row["seconds"] = time.perf_counter() - t0
    return row


def table(rows: List[Dict[str, Any]]):
    """The gathered rows as a pandas DataFrame when pandas is installed, else the list."""
    try:
        import pandas
    except ImportError:
        return list(rows)
    return pandas.DataFrame(rows)
