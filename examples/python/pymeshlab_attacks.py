#!/usr/bin/env python3
"""Watermark a mesh in a pymeshlab MeshSet, attack it with MeshLab's own filters, detect.

    pip install ./python pymeshlab          # after `cargo build --release --lib --no-default-features`
    python3 examples/python/pymeshlab_attacks.py [MESH] [--key KEY] [--payload HEX]

MESH defaults to data/meshes/bunny.obj (bundled). The current mesh of the MeshSet is watermarked in
one call (spectralmark.adapters.embed_meshset, as a MeshLab filter would), then each attack runs
on a fresh copy of the marked mesh: Laplacian smoothing (apply_coord_laplacian_smoothing, 1 and
3 steps) and quadric edge-collapse decimation (meshing_decimation_quadric_edge_collapse, to 90 %
and 70 % of the faces). Prints the bit errors per attack; exits non-zero only if the unattacked
marked mesh does not read back exactly.
"""

import argparse
import os
import sys
import time
from importlib import metadata

import pymeshlab

import spectralmark
from spectralmark.adapters import detect_meshset, embed_meshset

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def attacks(faces):
    """(name, function applying the attack to the current mesh of a MeshSet)."""
    return [
        ("none", lambda ms: None),
        ("Laplacian smoothing, 1 step",
         lambda ms: ms.apply_coord_laplacian_smoothing(stepsmoothnum=1)),
        ("Laplacian smoothing, 3 steps",
         lambda ms: ms.apply_coord_laplacian_smoothing(stepsmoothnum=3)),
        ("quadric decimation to 90 % faces",
         lambda ms: ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(0.9 * faces))),
        ("quadric decimation to 70 % faces",
         lambda ms: ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(0.7 * faces))),
    ]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mesh", nargs="?",
                    default=os.path.join(ROOT, "data", "meshes", "bunny.obj"))
    ap.add_argument("--key", default="pymeshlab example key")
    ap.add_argument("--payload", default="5a17c0ffee2009d2", help="hex, 4 bits per digit")
    args = ap.parse_args()
    bits = len(spectralmark.payload_bits(args.payload))

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(args.mesh)
    mesh = ms.current_mesh()
    faces = mesh.face_number()
    print(f"spectralmark {spectralmark.version()} ({spectralmark.library_path()}), "
          f"pymeshlab {metadata.version('pymeshlab')}")
    print(f"{os.path.basename(args.mesh)}: {mesh.vertex_number()} vertices, {faces} faces; "
          f"payload {args.payload} ({bits} bits)")

    t0 = time.perf_counter()
    report = embed_meshset(ms, args.key, args.payload)  # the current mesh, in place
    print(f"embedded in {time.perf_counter() - t0:.1f} s: {report.patches_used} patches of "
          f"capacity {report.capacity}, {report.iterations} rounds, "
          f"min margin {report.min_margin:.3f}")
    marked_id = ms.current_mesh_id()

    rows = []
    for name, attack in attacks(faces):
        ms.set_current_mesh(marked_id)
        ms.generate_copy_of_current_mesh()  # the copy becomes the current mesh
        attack(ms)
        m = ms.current_mesh()
        t0 = time.perf_counter()
        try:
            d = detect_meshset(ms, args.key)  # the defaults: only the key
            errors = (str(d.bit_errors(args.payload)) if d.bits.size == bits else "-")
            result = (errors, f"{d.min_margin:.3f}", "yes" if d.found else "no")
        except spectralmark.SpectralmarkError as e:
            result = ("-", "-", e.name)
        rows.append((name, str(m.face_number()), *result, f"{time.perf_counter() - t0:.1f}"))
        ms.delete_current_mesh()

    head = ("attack", "faces", f"bit errors /{bits}", "min margin", "found", "detect s")
    widths = [max(len(r[i]) for r in rows + [head]) for i in range(len(head))]
    line = lambda r: "  ".join(c.ljust(w) if i == 0 else c.rjust(w)  # noqa: E731
                               for i, (c, w) in enumerate(zip(r, widths)))
    print()
    print(line(head))
    print(line(["-" * w for w in widths]))
    for r in rows:
        print(line(r))
    if rows[0][2] != "0":
        sys.exit("FAILED: the unattacked marked mesh does not read back")


if __name__ == "__main__":
    main()
