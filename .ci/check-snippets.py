#!/usr/bin/env python3
"""Holds the code blocks of README.md and docs/*.md to what the code does.

Every fenced block with a language (sh, rust, c, cpp, python) must be preceded by a marker
line saying how it is checked; a block without one fails, as does a block without a
language that looks like a call. The markers (an HTML comment, invisible on GitHub):

    <!-- check: run -->            sh: each command runs in a scratch directory (with `data/`
                                   of the repository and `spectralmark` on PATH) and must exit
                                   0; the comment lines right after a command ("# ...") are the
                                   output it claims, each one a whole line of what it printed
                                   ("..." matches anything).
    <!-- check: python EXPR -->    python: runs after a prelude that imports numpy as np and
                                   spectralmark as sm and loads `vertices, faces` from
                                   data/meshes/bunny.obj (numpy arrays), in a scratch
                                   directory holding bunny.obj; then EXPR must be true.
    <!-- check: part-of FILE -->   a fragment of the whole program FILE (run by the test
                                   command): its lines must appear in FILE in order (spaces
                                   normalised, comments and blank lines of the block ignored).
    <!-- check: synopsis -->       sh: a summary of the command line: every `--flag` of each
                                   `spectralmark SUBCOMMAND` line must be in that
                                   subcommand's --help.
    <!-- check: names -->          rust: an API tour, not a program: every item it names
                                   (`spectralmark::f`, `use spectralmark::{A, b}`, `Type::f(`)
                                   must be a public item of that name in src/.
    <!-- check: skip REASON -->    not run here, for the reason given (e.g. installs into the
                                   system, or runs for hours; the test command runs it
                                   elsewhere).

    python3 .ci/check-snippets.py [--python PY] [--bin DIR] [--kinds K,...] [FILES...]

--python: the interpreter with the spectralmark package installed (default: this one);
--bin: the directory of the `spectralmark` binary (default: $CARGO_TARGET_DIR/release or
target/release); --kinds: check only the blocks of these markers (e.g. python), the
others are still required to have one. Exits 1 with every failure listed, 0 when all blocks hold.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LANGS = {"sh", "bash", "rust", "c", "cpp", "c++", "python"}
MARKER = re.compile(r"^<!--\s*check:\s*(\S+)\s*(.*?)\s*-->\s*$")
LOOKS_LIKE_A_CALL = re.compile(r"(^|\s)(spectralmark |cargo |sm_\w+\(|sm\.\w+\(|pip )")

PRELUDE = """
import numpy as np
import spectralmark as sm
def _read_obj(path):
    v, f = [], []
    for line in open(path):
        p = line.split()
        if p and p[0] == "v":
            v.append([float(x) for x in p[1:4]])
        elif p and p[0] == "f":
            i = [int(t.split("/")[0]) - 1 for t in p[1:]]
            f += [(i[0], i[k], i[k + 1]) for k in range(1, len(i) - 1)]
    return np.array(v, dtype=np.float64), np.array(f, dtype=np.int64)
vertices, faces = _read_obj("bunny.obj")
"""


class Block:
    def __init__(self, path: Path, line: int, lang: str, text: str, marker):
        self.path, self.line, self.lang, self.text, self.marker = path, line, lang, text, marker

    def where(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def blocks(path: Path):
    lines = path.read_text().split("\n")
    i = 0
    while i < len(lines):
        m = re.match(r"^```\s*([A-Za-z+]*)\s*$", lines[i])
        if not m:
            i += 1
            continue
        lang, start = m.group(1).lower(), i + 1
        j = start
        while j < len(lines) and lines[j].strip() != "```":
            j += 1
        marker = None
        k = i - 1
        while k >= 0 and not lines[k].strip():
            k -= 1
        if k >= 0:
            mm = MARKER.match(lines[k].strip())
            if mm:
                marker = (mm.group(1), mm.group(2))
        yield Block(path, start, lang, "\n".join(lines[start:j]), marker)
        i = j + 1


def code_lines(text: str, lang: str):
    """The block's lines without comments and blank lines, spaces normalised."""
    if lang not in ("sh", "bash", "python"):
        # Block comments, across lines too, keeping the line breaks.
        text = re.sub(r"/\*.*?\*/", lambda m: "\n" * m.group(0).count("\n"), text, flags=re.S)
    out = []
    for line in text.split("\n"):
        if lang in ("sh", "bash", "python"):
            line = re.sub(r"(^|\s)#.*$", "", line)
        else:
            line = re.sub(r"//.*$", "", line)
            line = re.sub(r"/\*.*?\*/", "", line)
        line = " ".join(line.split())
        if line:
            out.append(line)
    return out


def check_part_of(b: Block, target: str):
    f = ROOT / target
    if not f.is_file():
        return [f"{b.where()}: part-of {target}: no such file"]
    prog = code_lines(f.read_text(), b.lang)
    # The program's lines joined, so that a call the block wraps differently still matches.
    hay = " ".join(prog)
    pos = 0
    for line in code_lines(b.text, b.lang):
        at = hay.find(line, pos)
        if at < 0:
            return [f"{b.where()}: this line is not in {target} (after what matched before):\n"
                    f"    {line}"]
        pos = at + len(line)
    return []


def sh_commands(text: str):
    """(command, [expected output lines]) in order; continuation lines joined."""
    cmds, cur, expect = [], None, []
    lines = text.split("\n")
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("#"):
            if cur is not None:
                expect.append(line[1:].strip())
            i += 1
            continue
        if not line.strip():
            i += 1
            continue
        if cur is not None:
            cmds.append((cur, expect))
        cur, expect = line, []
        while cur.rstrip().endswith("\\") and i + 1 < len(lines):
            i += 1
            cur = cur.rstrip()[:-1] + " " + lines[i].strip()
        i += 1
    if cur is not None:
        cmds.append((cur, expect))
    return cmds


def matches(expected: str, output: str) -> bool:
    """Whether some whole line of the output is the claimed one ("..." matches anything)."""
    pattern = re.compile(r".*?".join(re.escape(p.strip()) for p in expected.split("...")))
    return any(pattern.fullmatch(line.strip()) for line in output.split("\n"))


def scratch() -> Path:
    d = Path(tempfile.mkdtemp(prefix="sm-snippet-"))
    (d / "data").symlink_to(ROOT / "data")
    shutil.copy(ROOT / "data" / "meshes" / "bunny.obj", d / "bunny.obj")
    return d


def check_run(b: Block, env):
    errors = []
    d = scratch()
    try:
        for cmd, expect in sh_commands(b.text):
            r = subprocess.run(["bash", "-c", cmd], cwd=d, env=env, capture_output=True,
                               text=True)
            out = r.stdout + r.stderr
            if r.returncode != 0:
                errors.append(f"{b.where()}: `{cmd}` exited {r.returncode}:\n{out[-2000:]}")
                break
            for e in expect:
                if not matches(e, out):
                    errors.append(f"{b.where()}: `{cmd}` did not print what the block claims:\n"
                                  f"    claimed: {e}\n    printed:\n" +
                                  "\n".join("      " + l for l in out.strip().split("\n")))
    finally:
        shutil.rmtree(d, ignore_errors=True)
    return errors


def check_python(b: Block, expr: str, python: str):
    if not expr:
        return [f"{b.where()}: `check: python` needs the expression that must hold"]
    d = scratch()
    try:
        src = PRELUDE + "\n" + b.text + f"\nassert ({expr}), {expr!r}\nprint('snippet holds:', {expr!r})\n"
        r = subprocess.run([python, "-c", src], cwd=d, capture_output=True, text=True)
        if r.returncode != 0:
            return [f"{b.where()}: the Python block fails ({expr}):\n{(r.stdout + r.stderr)[-2000:]}"]
        return []
    finally:
        shutil.rmtree(d, ignore_errors=True)


_help_cache = {}


def check_synopsis(b: Block, env):
    errors = []
    for line in b.text.split("\n"):
        line = re.sub(r"#.*$", "", line)
        m = re.match(r"^\s*spectralmark\s+([a-z]+)", line)
        if m:
            sub = m.group(1)
        elif not line.startswith(" ") or "sub" not in locals():
            continue
        if sub not in _help_cache:
            r = subprocess.run(["spectralmark", sub, "--help"], env=env, capture_output=True,
                               text=True)
            if r.returncode != 0:
                errors.append(f"{b.where()}: `spectralmark {sub}` is not a command: {r.stderr.strip()}")
                _help_cache[sub] = None
            else:
                _help_cache[sub] = r.stdout
        helptext = _help_cache[sub]
        if helptext is None:
            continue
        for flag in re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", line):
            if not re.search(re.escape(flag) + r"(?![\w-])", helptext):
                errors.append(f"{b.where()}: `spectralmark {sub}` has no option {flag}")
    return errors


_pub_items = None


def check_names(b: Block):
    global _pub_items
    if _pub_items is None:
        _pub_items = set()
        for f in (ROOT / "src").rglob("*.rs"):
            t = f.read_text()
            _pub_items.update(re.findall(
                r"\bpub(?:\([a-z]+\))?\s+(?:const\s+|unsafe\s+|extern\s+\"C\"\s+)*"
                r"(?:fn|struct|enum|trait|type|const|static|mod)\s+(\w+)", t))
            for group in re.findall(r"\bpub use [\w:]+::\{([^}]*)\}", t):
                _pub_items.update(re.findall(r"(\w+)\s*(?:,|$)", group))
            _pub_items.update(re.findall(r"\bpub use [\w:]+::(\w+);", t))
    text = re.sub(r"//.*$", "", b.text, flags=re.M)
    names = set(re.findall(r"\bspectralmark::([A-Za-z_]\w*)", text))
    for group in re.findall(r"use spectralmark::\{([^}]*)\}", text):
        names.update(n.strip() for n in group.split(",") if n.strip())
    names.update(re.findall(r"\b[A-Z]\w*::([a-z_]\w*)\(", text))
    # Trait methods every type has (Default, Clone, From) are no items of this crate.
    missing = sorted(n for n in names if n not in _pub_items and n not in ("default", "clone", "from"))
    return [f"{b.where()}: names no public item of src/: {', '.join(missing)}"] if missing else []


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--python", default=sys.executable)
    ap.add_argument("--bin", default=None)
    ap.add_argument("--kinds", default=None)
    ap.add_argument("files", nargs="*")
    a = ap.parse_args()
    if os.sep in a.python:  # the blocks run from a scratch directory
        a.python = os.path.abspath(a.python)
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    if not target.is_absolute():
        target = ROOT / target
    bindir = Path(a.bin) if a.bin else target / "release"
    if not (bindir / "spectralmark").is_file() and a.kinds != "python":
        print(f"check-snippets: {bindir}/spectralmark not found (cargo build --release)",
              file=sys.stderr)
        return 1
    env = dict(os.environ, PATH=f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}")
    files = [Path(f).resolve() for f in a.files] or [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    errors, counts = [], {}
    t0 = time.time()
    for f in files:
        for b in blocks(f):
            if b.lang not in LANGS:
                if not b.lang and any(LOOKS_LIKE_A_CALL.search(l) for l in b.text.split("\n")):
                    errors.append(f"{b.where()}: a block without a language that shows a call: "
                                  "give it one (sh, c, ...) and a check marker")
                continue
            if b.marker is None:
                errors.append(f"{b.where()}: {b.lang} block without a check marker "
                              "(<!-- check: run | python EXPR | part-of FILE | synopsis | names | skip REASON -->)")
                continue
            kind, arg = b.marker
            if a.kinds and kind not in a.kinds.split(","):
                continue
            counts[kind] = counts.get(kind, 0) + 1
            if kind == "run" and b.lang in ("sh", "bash"):
                errors += check_run(b, env)
            elif kind == "python" and b.lang == "python":
                errors += check_python(b, arg, a.python)
            elif kind == "part-of":
                errors += check_part_of(b, arg)
            elif kind == "synopsis" and b.lang in ("sh", "bash"):
                errors += check_synopsis(b, env)
            elif kind == "names" and b.lang == "rust":
                errors += check_names(b)
            elif kind == "skip":
                if not arg:
                    errors.append(f"{b.where()}: `check: skip` needs its reason")
            else:
                errors.append(f"{b.where()}: marker `{kind}` does not apply to a {b.lang} block")
    summary = ", ".join(f"{v} {k}" for k, v in sorted(counts.items()))
    for e in errors:
        print("FAIL " + e, file=sys.stderr)
    print(f"check-snippets: {sum(counts.values())} blocks ({summary}) in {time.time() - t0:.1f} s: "
          f"{'all hold' if not errors else f'{len(errors)} failed'}")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
