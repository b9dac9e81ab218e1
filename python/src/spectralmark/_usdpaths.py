"""Where a USD file may send the reader: the asset-path policy of :mod:`spectralmark.usd`.

A stage from a stranger names other files: sublayers, references, payloads, value clips, and
in a ``.usdz`` package the members that hold them. Each name is checked here, as written and
before the file it names is opened, against one rule: it resolves inside the asset's own
directory (for a plain file) or inside its package (for a ``.usdz``). Refused, each with an
:class:`UnsafeAssetPathError` that names only the path as written:

- absolute paths (``/etc/x.usda``, ``~/x``, ``C:/x``, ``C:\\x``) and URLs or resolver schemes
  (``file:``, ``http:``, ``omniverse:``...);
- any ``..`` segment, even one that would come back inside;
- percent-encoded bytes (``%2e%2e%2f``: USD does not decode them, a web server or another
  resolver might) and backslashes (``..\\x``: a separator on Windows);
- package-relative forms (``pkg.usdz[member]``) and expressions (a path in backticks);
- NUL and other control characters;
- a path whose file, after following every symlink, lies outside the directory.

The rule is checked by this module alone; there is no option to turn it off.
"""

from __future__ import annotations

import os
import posixpath
import re
import stat
import zipfile
from typing import Dict, List

_PERCENT = re.compile(r"%[0-9A-Fa-f]{2}")
_SCHEME_OR_DRIVE = re.compile(r"^[A-Za-z][A-Za-z0-9+.\-]*:")


class UnsafeAssetPathError(ValueError):
    """A path in the file (a layer's asset path or a package member) that could reach outside
    the asset: refused before anything it names is opened. ``.path`` is the path as written."""

    def __init__(self, path: str, why: str) -> None:
        super().__init__(f"asset path {path!r} refused: {why}")
        self.path = path


def check_syntax(path: str) -> None:
    """Refuses a path, as written, that is not a plain relative path of forward-slash segments
    with no ``..`` (see the module's list)."""
    if any(ord(ch) < 0x20 or ord(ch) == 0x7F for ch in path):
        raise UnsafeAssetPathError(path, "it contains control characters")
    if path.startswith("`"):
        raise UnsafeAssetPathError(path, "asset path expressions are not evaluated")
    if "\\" in path:
        raise UnsafeAssetPathError(path, "backslashes are not path separators here")
    if _PERCENT.search(path):
        raise UnsafeAssetPathError(path, "percent-encoded characters are not decoded")
    if path.startswith("/") or path.startswith("~") or _SCHEME_OR_DRIVE.match(path):
        raise UnsafeAssetPathError(path, "absolute paths and URLs are not followed")
    if "[" in path or "]" in path:
        raise UnsafeAssetPathError(path, "package-relative paths are not followed")
    if ".." in path.split("/"):
        raise UnsafeAssetPathError(path, "'..' segments are not followed")


def _inside(path: str, directory: str) -> bool:
    return os.path.commonpath([path, directory]) == directory


def resolve_in_directory(path: str, anchor_dir: str, root_dir: str) -> str:
    """The file ``path`` names, relative to the directory of the layer that names it
    (``anchor_dir``), after checking that it stays inside ``root_dir`` (a real path) with
    every symlink followed; refused when it does not, or when it is not a regular file. The
    file itself is not opened."""
    check_syntax(path)
    candidate = os.path.normpath(os.path.join(anchor_dir, path))
    real = os.path.realpath(candidate)
    if not _inside(real, root_dir):
        raise UnsafeAssetPathError(path, "it leaves the asset's directory (through a symlink)")
    if not os.path.isfile(real):
        raise UnsafeAssetPathError(path, "no such file in the asset's directory")
    return candidate


def resolve_in_package(path: str, anchor_member: str, members: Dict[str, zipfile.ZipInfo]) -> str:
    """The package member ``path`` names, relative to the member that names it; refused when
    it is not a member of the package."""
    check_syntax(path)
    name = posixpath.normpath(posixpath.join(posixpath.dirname(anchor_member), path))
    if name not in members:
        raise UnsafeAssetPathError(path, "no such member in the package")
    return name


def package_members(path: str) -> List[zipfile.ZipInfo]:
    """The members of the ``.usdz`` package ``path`` in their order, read from its central
    directory only (no member's data is read), each name checked as an asset path and each
    entry as the USDZ specification requires: stored (not compressed), not encrypted, a
    regular file (not a symlink), its data inside the file, no name twice."""
    size = os.path.getsize(path)
    try:
        with zipfile.ZipFile(path) as z:
            infos = z.infolist()
    except zipfile.BadZipFile as e:
        raise ValueError(f"{os.path.basename(path)}: not a USDZ package (not a zip file: {e})") from None
    seen = set()
    out = []
    for info in infos:
        name = info.filename
        check_syntax(name)
        if name.endswith("/"):
            continue  # a directory entry: no data (not written back: usd-core's writer adds files)
        if name in seen:
            raise UnsafeAssetPathError(name, "the package holds two members of this name")
        seen.add(name)
        if (info.external_attr >> 16) and stat.S_ISLNK(info.external_attr >> 16):
            raise UnsafeAssetPathError(name, "symlink members are not followed")
        if info.flag_bits & 0x1:
            raise ValueError(f"package member {name!r} is encrypted (USDZ members are not)")
        if info.compress_type != zipfile.ZIP_STORED:
            raise ValueError(f"package member {name!r} is compressed (USDZ members are stored)")
        if info.header_offset + 30 + len(name) + info.file_size > size:
            raise ValueError(f"package member {name!r} declares more bytes than the file has")
        out.append(info)
    if not out:
        raise ValueError(f"{os.path.basename(path)}: an empty package")
    return out
