#!/usr/bin/env python3
"""Fails unless the baseline's SmParams is a prefix of the build's (abi/check.sh).

   python3 abi/layout_prefix.py BASELINE.abi BUILD.abi [STRUCT]
   python3 abi/layout_prefix.py --self-test BASELINE.abi [STRUCT]

abidiff's suppression of appended SmParams fields (abi/suppressions.abignore) matches the
struct by name whatever else changed (libabigail 2.2: a swap of two fields of one type passes
it), so the layout is compared here: every field of the baseline, in order, must be in the
build at the same offset with the same type, and the build may only add fields after them.
Types are compared by name (pointers, qualifiers and function types spelled out), not by
abidw's ids. --self-test checks that an appended field passes and that a swap, a retyped
field and a removed field fail, on copies of the baseline's own struct.
"""
import copy
import sys
import xml.etree.ElementTree as ET


def definition(root, struct):
    for c in root.iter("class-decl"):
        if c.get("name", "").split("::")[-1] == struct and c.get("is-declaration-only") != "yes":
            return c
    sys.exit(f"layout_prefix: no definition of {struct}")


def layout(root, struct):
    by_id = {e.get("id"): e for e in root.iter() if e.get("id")}

    def name(type_id, depth=0):
        e = by_id.get(type_id)
        if e is None or depth > 20:
            return "?" + str(type_id)
        nested = lambda: name(e.get("type-id"), depth + 1)  # noqa: E731
        if e.tag == "pointer-type-def":
            return nested() + "*"
        if e.tag == "qualified-type-def":
            return " ".join([q for q in ("const", "volatile") if e.get(q) == "yes"] + [nested()])
        if e.tag == "typedef-decl":
            return e.get("name") + "=" + nested()
        if e.tag == "function-type":
            ps = [name(p.get("type-id"), depth + 1) for p in e.findall("parameter")]
            r = e.find("return")
            return f"fn({', '.join(ps)})->{name(r.get('type-id'), depth + 1) if r is not None else 'void'}"
        return e.get("name") or e.tag

    c = definition(root, struct)
    fields = [
        (int(dm.get("layout-offset-in-bits")), dm.find("var-decl").get("name"), name(dm.find("var-decl").get("type-id")))
        for dm in c.findall("data-member")
    ]
    return fields, int(c.get("size-in-bits"))


def problems(base_root, build_root, struct):
    (base, base_size), (build, build_size) = layout(base_root, struct), layout(build_root, struct)
    out = [
        f"field {i}: baseline {b}, build {n or 'none'}"
        for i, (b, n) in enumerate(zip(base, build + [None] * len(base)))
        if b != n
    ]
    if build_size < base_size:
        out.append(f"size {base_size} -> {build_size} bits")
    return out, len(base), base_size, len(build) - len(base)


def self_test(path, struct):
    base = ET.parse(path).getroot()

    def variant(edit):
        root = copy.deepcopy(base)
        c = definition(root, struct)
        edit(c, c.findall("data-member"))
        return problems(base, root, struct)[0]

    def append(c, dms):
        extra = copy.deepcopy(dms[-1])
        extra.set("layout-offset-in-bits", c.get("size-in-bits"))
        extra.find("var-decl").set("name", "appended")
        c.append(extra)
        c.set("size-in-bits", str(int(c.get("size-in-bits")) + 64))

    def swap(c, dms):
        a, b = dms[2].find("var-decl"), dms[3].find("var-decl")
        na, nb = a.get("name"), b.get("name")
        a.set("name", nb)
        b.set("name", na)

    def retype(c, dms):
        ids = [d.find("var-decl").get("type-id") for d in dms]
        other = next(i for i in ids if i != ids[0])
        dms[0].find("var-decl").set("type-id", other)

    def remove(c, dms):
        c.remove(dms[-1])

    cases = [("unchanged", lambda c, d: None, True), ("appended", append, True),
             ("swapped", swap, False), ("retyped", retype, False), ("removed", remove, False)]
    failed = 0
    for label, edit, should_pass in cases:
        passed = not variant(edit)
        print(f"self-test {label}: {'passes' if passed else 'fails'} (should {'pass' if should_pass else 'fail'})")
        failed += passed != should_pass
    sys.exit(1 if failed else 0)


def main():
    if sys.argv[1] == "--self-test":
        self_test(sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else "SmParams")
    struct = sys.argv[3] if len(sys.argv) > 3 else "SmParams"
    bad, n, size, appended = problems(ET.parse(sys.argv[1]).getroot(), ET.parse(sys.argv[2]).getroot(), struct)
    if bad:
        print(f"layout_prefix: {struct} is not the baseline's with fields appended:")
        print("\n".join("  " + b for b in bad))
        sys.exit(1)
    print(f"{struct}: the baseline's {n} fields ({size} bits) unchanged, {appended} appended")


main()
