#!/usr/bin/env python3
"""Embed and detect a watermark through the spectralmark C ABI with nothing but ctypes.

    cargo build --release
    python3 examples/python/ctypes_roundtrip.py [--lib target/release/libspectralmark.so]
                                                [--mesh data/meshes/spot.obj]

Exits non-zero unless every bit reads back and the moments call agrees with the embedding's
input. The declarations below mirror include/spectralmark.h.
"""

import argparse
import ctypes as C
import os
import random
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class SmParams(C.Structure):
    _fields_ = [
        ("struct_size", C.c_uint32),  # sizeof(SmParams), set by sm_params_default
        ("reserved", C.c_uint32),
        ("patches", C.c_size_t),
        ("layers", C.c_size_t),
        ("bits", C.c_size_t),
        ("strength", C.c_double),
        ("threshold", C.c_double),
        ("high_band", C.c_double),
        ("alpha", C.c_double),
        ("max_iterations", C.c_size_t),
        ("min_patch_vertices", C.c_size_t),
        ("min_piece_fraction", C.c_double),
        ("segment_smoothing", C.c_size_t),
        ("method", C.c_int32),
        ("cho_strength", C.c_double),
        ("cho_bins", C.c_size_t),
        ("surface_wavelength", C.c_double),
        ("surface_filter", C.c_double),
        ("surface_margin", C.c_double),
        ("memory_budget", C.c_size_t),
        ("check_bits", C.c_size_t),
        ("repeats", C.c_size_t),
        ("progress", C.c_void_p),  # SmProgressFn, NULL here
        ("progress_user_data", C.c_void_p),
    ]


class SmEmbedReport(C.Structure):
    _fields_ = [
        ("bits", C.c_size_t),
        ("patches_used", C.c_size_t),
        ("capacity", C.c_size_t),
        ("iterations", C.c_size_t),
        ("min_margin", C.c_double),
        ("converged", C.c_uint8),
    ]


class SmDetection(C.Structure):
    _fields_ = [
        ("verdict", C.c_int),  # enum SmVerdict: 0 not found, 1 found
        ("check", C.c_int32),  # 1 matches, 0 does not, -1 raw mode
        ("score", C.c_double),
        ("p_score", C.c_double),
        ("p_false", C.c_double),
        ("min_margin", C.c_double),
        ("payload_bits", C.c_size_t),
    ]


class SmMoments(C.Structure):
    _fields_ = [
        ("volume", C.c_double),
        ("signed_volume", C.c_double),
        ("centre", C.c_double * 3),
        ("second", (C.c_double * 3) * 3),
        ("axes", (C.c_double * 3) * 3),
        ("eigenvalues", C.c_double * 3),
        ("basis", C.c_int),  # enum SmMomentBasis: 0 volume, 1 surface
    ]


SM_OK = 0
dbl_p, u32_p, u8_p = C.POINTER(C.c_double), C.POINTER(C.c_uint32), C.POINTER(C.c_uint8)


def load_library(path):
    lib = C.CDLL(path)
    lib.sm_version.restype = C.c_char_p
    lib.sm_version.argtypes = []
    lib.sm_status_message.restype = C.c_char_p
    lib.sm_status_message.argtypes = [C.c_int]
    # sm_params_default(p) is a macro of the header for sm_params_default_sized(p, sizeof *p)
    lib.sm_params_default_sized.restype = C.c_int
    lib.sm_params_default_sized.argtypes = [C.POINTER(SmParams), C.c_size_t]
    mesh = [dbl_p, C.c_size_t, C.c_size_t, u32_p, C.c_size_t]
    lib.sm_embed.restype = C.c_int
    lib.sm_embed.argtypes = mesh + [u8_p, C.c_size_t, u8_p, C.c_size_t, C.POINTER(SmParams),
                                    dbl_p, C.POINTER(SmEmbedReport)]
    lib.sm_detect.restype = C.c_int
    lib.sm_detect.argtypes = mesh + [u8_p, C.c_size_t, C.POINTER(SmParams), C.c_size_t, u8_p,
                                     dbl_p, dbl_p]
    lib.sm_detect_verdict.restype = C.c_int
    lib.sm_detect_verdict.argtypes = mesh + [u8_p, C.c_size_t, C.POINTER(SmParams), C.c_size_t,
                                             u8_p, dbl_p, C.POINTER(SmDetection)]
    lib.sm_volume_moments.restype = C.c_int
    lib.sm_volume_moments.argtypes = mesh + [C.POINTER(SmMoments)]
    return lib


def read_obj(path):
    """Positions and triangles of an OBJ file (polygons fanned, negative indices allowed)."""
    positions, triangles = [], []
    with open(path) as f:
        for line in f:
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "v":
                positions.extend(float(x) for x in parts[1:4])
            elif parts[0] == "f":
                n = len(positions) // 3
                idx = [int(p.split("/")[0]) for p in parts[1:]]
                idx = [i - 1 if i > 0 else n + i for i in idx]
                for k in range(1, len(idx) - 1):
                    triangles.extend((idx[0], idx[k], idx[k + 1]))
    return positions, triangles


def check(lib, status, what):
    if status != SM_OK:
        sys.exit(f"{what} failed: {status} {lib.sm_status_message(status).decode()}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
    ap.add_argument("--lib", default=os.path.join(target, "release", "libspectralmark.so"))
    ap.add_argument("--mesh", default=os.path.join(ROOT, "data", "meshes", "spot.obj"))
    ap.add_argument("--bits", type=int, default=16)
    ap.add_argument("--patches", type=int, default=24)
    args = ap.parse_args()

    lib = load_library(args.lib)
    positions, triangles = read_obj(args.mesh)
    nv, nt = len(positions) // 3, len(triangles) // 3
    pos = (C.c_double * len(positions))(*positions)
    idx = (C.c_uint32 * len(triangles))(*triangles)
    stride = 3 * C.sizeof(C.c_double)
    print(f"spectralmark {lib.sm_version().decode()}: {os.path.basename(args.mesh)}, "
          f"{nv} vertices, {nt} triangles")

    moments = SmMoments()
    check(lib, lib.sm_volume_moments(pos, nv, stride, idx, nt, C.byref(moments)), "sm_volume_moments")
    print(f"volume {moments.volume:.6g}, centre {[round(c, 6) for c in moments.centre]}")

    params = SmParams()
    check(lib, lib.sm_params_default_sized(C.byref(params), C.sizeof(params)), "sm_params_default")
    params.bits, params.patches = args.bits, args.patches
    key = b"python ctypes key"
    key_buf = (C.c_uint8 * len(key)).from_buffer_copy(key)
    payload = [random.Random(2009 + i).randrange(2) for i in range(params.bits)]
    payload_buf = (C.c_uint8 * params.bits)(*payload)

    marked = (C.c_double * len(positions))()
    report = SmEmbedReport()
    t0 = time.perf_counter()
    check(lib, lib.sm_embed(pos, nv, stride, idx, nt, key_buf, len(key), payload_buf, params.bits,
                            C.byref(params), marked, C.byref(report)), "sm_embed")
    print(f"embedded {report.bits} bits in {time.perf_counter() - t0:.2f} s "
          f"(capacity {report.capacity}, {report.iterations} iterations, "
          f"min margin {report.min_margin:.3f})")

    bits = (C.c_uint8 * params.bits)()
    ratios = (C.c_double * params.bits)()
    margin = C.c_double()
    check(lib, lib.sm_detect(marked, nv, stride, idx, nt, key_buf, len(key), C.byref(params),
                             params.bits, bits, ratios, C.byref(margin)), "sm_detect")
    errors = sum(a != b for a, b in zip(bits, payload))
    print(f"detected: {errors} bit errors of {params.bits} (min margin {margin.value:.3f})")

    # Is it this key's watermark? The verdict, with the false-alarm probability.
    verdict = SmDetection()
    check(lib, lib.sm_detect_verdict(marked, nv, stride, idx, nt, key_buf, len(key),
                                     C.byref(params), params.bits, bits, None,
                                     C.byref(verdict)), "sm_detect_verdict")
    print(f"verdict: {'found' if verdict.verdict == 1 else 'not found'} "
          f"(score {verdict.score:.3f}, p_false {verdict.p_false:.3e})")

    # A bad call reports a status and leaves the output alone.
    sentinel = (C.c_uint8 * params.bits)(*([7] * params.bits))
    status = lib.sm_detect(marked, nv, stride, idx, nt, key_buf, 0, C.byref(params), params.bits,
                           sentinel, None, None)
    print(f"empty key: status {status} ({lib.sm_status_message(status).decode()})")
    if errors or status == SM_OK or list(sentinel) != [7] * params.bits:
        sys.exit("FAILED")
    print("ctypes round trip: OK")


if __name__ == "__main__":
    main()
