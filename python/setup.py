"""Build hook: compiles the C library (the crate one directory up) and puts it into the package.

`pip install ./python` and `pip wheel ./python` run cargo through setuptools-rust, so the
library inside the wheel is always the one built from this source, never a stale copy. The
cargo command is the C library's own build, `cargo build --release --lib --no-default-features`
(core only, no CLI): cargo's `--crate-type` list is the crate's own, so a library already built
by that command in $CARGO_TARGET_DIR (default: <repo>/target) is reused as is instead of being
compiled again. The wheel holds no Python extension (the package loads the library with
ctypes), so it is tagged py3-none-<platform>: any Python 3 on this platform.
"""

import os
from pathlib import Path

from setuptools import setup
from setuptools_rust import Binding, RustExtension
from setuptools_rust.build import build_rust

HERE = Path(__file__).resolve().parent
MANIFEST = HERE.parent / "Cargo.toml"
LIB = "libspectralmark.so"

if not MANIFEST.is_file():
    raise SystemExit(
        f"spectralmark: {MANIFEST} not found. The Python package builds the Rust library from "
        "the repository it sits in: run `pip install ./python` (or `pip wheel ./python`) from "
        "a clone, or install a wheel built there.")


class BuildLibrary(build_rust):
    """setuptools-rust's build, with the library installed under its own name
    (spectralmark/libspectralmark.so) instead of a Python extension's (it is not one)."""

    def get_dylib_ext_path(self, ext, target_fname):
        return str(Path(super().get_dylib_ext_path(ext, target_fname)).with_name(LIB))


cmdclass = {"build_rust": BuildLibrary}

try:
    try:
        from setuptools.command.bdist_wheel import bdist_wheel
    except ImportError:  # setuptools < 70.1
        from wheel.bdist_wheel import bdist_wheel

    class LibraryWheel(bdist_wheel):
        """Platform specific (it carries a compiled library), Python and ABI independent."""

        def get_tag(self):
            _, _, plat = super().get_tag()
            return "py3", "none", plat

    cmdclass["bdist_wheel"] = LibraryWheel
except ImportError:  # pragma: no cover
    pass

setup(
    cmdclass=cmdclass,
    rust_extensions=[
        RustExtension(
            "spectralmark.libspectralmark",
            path=os.path.relpath(MANIFEST),
            binding=Binding.NoBinding,
            # The C library's build exactly: the same features and crate types as
            # `cargo build --release --lib --no-default-features`, hence the same artifacts.
            args=["--no-default-features", "--crate-type", "rlib,cdylib,staticlib"],
            py_limited_api=False,
        )
    ],
)
