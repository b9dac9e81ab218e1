"""Build hook: bundles the already built shared library into the wheel when one is found.

Looked up, in order: $SPECTRALMARK_LIB, $CARGO_TARGET_DIR/release/libspectralmark.so, then
<repo>/target/release/libspectralmark.so. Without one the package is pure Python and finds the
library at run time (see spectralmark._lib). Set SPECTRALMARK_NO_BUNDLE=1 to never bundle.
"""

import os
import shutil
from pathlib import Path

from setuptools import Distribution, setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
LIB = "libspectralmark.so"


def find_built_library():
    if os.environ.get("SPECTRALMARK_NO_BUNDLE"):
        return None
    candidates = []
    if os.environ.get("SPECTRALMARK_LIB"):
        candidates.append(Path(os.environ["SPECTRALMARK_LIB"]).resolve())
    if os.environ.get("CARGO_TARGET_DIR"):
        candidates.append(Path(os.environ["CARGO_TARGET_DIR"]) / "release" / LIB)
    candidates.append(HERE.parent / "target" / "release" / LIB)
    return next((c for c in candidates if c.is_file()), None)


class BuildPyWithLibrary(build_py):
    def run(self):
        super().run()
        lib = find_built_library()
        if lib is not None:
            dest = Path(self.build_lib) / "spectralmark" / LIB
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(lib, dest)
            print(f"spectralmark: bundled {lib}")


cmdclass = {"build_py": BuildPyWithLibrary}

try:  # a bundled .so makes the wheel platform specific
    try:
        from setuptools.command.bdist_wheel import bdist_wheel
    except ImportError:  # setuptools < 70.1
        from wheel.bdist_wheel import bdist_wheel

    class PlatformWheel(bdist_wheel):
        def finalize_options(self):
            super().finalize_options()
            if find_built_library() is not None:
                self.root_is_pure = False

        def get_tag(self):
            python, abi, plat = super().get_tag()
            if not self.root_is_pure:
                python, abi = "py3", "none"  # ctypes only: any CPython 3 on this platform
            return python, abi, plat

    cmdclass["bdist_wheel"] = PlatformWheel
except ImportError:  # pragma: no cover
    pass

class MaybeBinaryDistribution(Distribution):
    """Installs to platlib, with a platform tag, when the wheel carries the library."""

    def has_ext_modules(self):
        return find_built_library() is not None


setup(cmdclass=cmdclass, distclass=MaybeBinaryDistribution)
