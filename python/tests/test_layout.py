#!/usr/bin/env python3
"""Checks the Python payloads and service settings against the Rust definitions.

    python tests/test_layout.py LAYOUT_JSON

LAYOUT_JSON is ``basepush_ipc_types::layout::layouts_json()`` (sizes, alignments,
iceoryx2 type names, every flattened field's offset, size and kind, the u32 codes,
and the services' settings and protocol attribute of ``ipc_types::ipc``), written by
``tests/tests/perception_python.rs`` from the Rust definitions themselves. Prints one
line per mismatch and exits 1 if there is any.
"""

import ctypes
import json
import re
import sys

import basepush
from basepush import CODES, PAYLOADS, PROTOCOL_KEY, PROTOCOL_VERSION, QOS

KINDS = {"u64": ctypes.c_uint64, "u32": ctypes.c_uint32, "f64": ctypes.c_double}


def flatten(struct, base=0, prefix=""):
    """(dotted name, offset, size, ctype) of every primitive field, in memory order."""
    out = []
    for name, ctype in struct._fields_:
        off = base + getattr(struct, name).offset
        if isinstance(ctype, type) and issubclass(ctype, ctypes.Structure):
            out += flatten(ctype, off, f"{prefix}{name}.")
        else:
            out.append((f"{prefix}{name}", off, ctypes.sizeof(ctype), ctype))
    return out


def upper_snake(camel):
    return re.sub(r"(?<!^)(?=[A-Z])", "_", camel).upper()


def check(layout):
    errors = []
    rust = {p["rust_name"]: p for p in layout["payloads"]}
    for name, r in rust.items():
        if r["fields"] and name not in PAYLOADS:
            errors.append(f"{name}: Rust payload missing in Python")
    for name, cls in PAYLOADS.items():
        r = rust.get(name)
        if r is None:
            errors.append(f"{name}: no such Rust payload")
            continue
        if cls.type_name() != r["type_name"]:
            errors.append(f"{name}: type_name {cls.type_name()!r} != Rust {r['type_name']!r}")
        if ctypes.sizeof(cls) != r["size"]:
            errors.append(f"{name}: size {ctypes.sizeof(cls)} != Rust {r['size']}")
        if ctypes.alignment(cls) != r["align"]:
            errors.append(f"{name}: alignment {ctypes.alignment(cls)} != Rust {r['align']}")
        py = flatten(cls)
        rf = r["fields"]
        if [f[0] for f in py] != [f["name"] for f in rf]:
            errors.append(f"{name}: fields {[f[0] for f in py]} != Rust {[f['name'] for f in rf]}")
            continue
        for (fname, off, size, ctype), f in zip(py, rf):
            if off != f["offset"] or size != f["size"]:
                errors.append(f"{name}.{fname}: offset/size {off}/{size} != Rust {f['offset']}/{f['size']}")
            if ctype is not KINDS[f["kind"]]:
                errors.append(f"{name}.{fname}: {ctype.__name__} is not Rust {f['kind']}")
    for enum, variants in layout["codes"].items():
        cls = CODES.get(enum)
        if cls is None:
            errors.append(f"codes: {enum} missing in Python")
            continue
        for variant, code in variants.items():
            got = getattr(cls, upper_snake(variant), None)
            if got != code:
                errors.append(f"codes: {enum}.{upper_snake(variant)} = {got} != Rust {code}")
    for key, value in layout["qos"].items():
        py = QOS.get(key)
        if py != value:
            errors.append(f"qos: {key} = {py} != Rust {value}")
    for key in QOS:
        if key not in layout["qos"]:
            errors.append(f"qos: {key} is not a Rust stream kind")
    protocol = layout["protocol"]
    if (PROTOCOL_KEY, PROTOCOL_VERSION) != (protocol["key"], protocol["version"]):
        errors.append(
            f"protocol attribute {PROTOCOL_KEY}={PROTOCOL_VERSION} != Rust "
            f"{protocol['key']}={protocol['version']}"
        )
    return errors


def main():
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    with open(sys.argv[1]) as f:
        layout = json.load(f)
    errors = check(layout)
    for e in errors:
        print(e)
    print(f"basepush {basepush.__name__}: {len(PAYLOADS)} payloads, {len(errors)} mismatches")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
