#!/usr/bin/env python3
"""Regenerates the configuration fuzz corpus in tests/fuzz/config/ (seeded, so the
same files come out every time): truncated and mutated copies of config/basepushd.toml
and config/tiago-bridge.toml, comments stripped so that every mutation lands on a key,
a value or a header. tests/tests/faults_config.rs feeds each file to the binary's
--check-config and checks the answer against MANIFEST.tsv.

Usage: python3 tests/fuzz/gen_config_corpus.py   (from the repository root)
"""

import os
import random
import re
import shutil

SEED = 17
PER_KIND = 8
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
OUT = os.path.join(ROOT, "tests", "fuzz", "config")
SOURCES = {
    "basepushd": os.path.join(ROOT, "config", "basepushd.toml"),
    "tiago-bridge": os.path.join(ROOT, "config", "tiago-bridge.toml"),
}
# Values no numeric, string or boolean key may take silently: "reject" means the binary
# must exit 2 naming the key; "any" means exit 0 (a legal value) or 2 naming the key.
HOSTILE = [
    ("nan", "reject"),
    ("inf", "reject"),
    ("-inf", "reject"),
    ("1e308", "any"),
    ("-1e308", "any"),
    ("5e-324", "any"),
    ("-1", "any"),
    ("0", "any"),
    ("99999999999999999999", "reject"),
    ('"text"', "any"),
    ("[1, 2]", "reject"),
    ("{ a = 1 }", "reject"),
    ("true", "any"),
    ('""', "any"),
]
KEY_LINE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.*)$")


def strip(text):
    """The file without comments and blank lines."""
    lines = []
    for line in text.splitlines():
        line = re.sub(r"\s+#.*$", "", line) if not line.lstrip().startswith("#") else ""
        if line.strip():
            lines.append(line.rstrip())
    return "\n".join(lines) + "\n"


def key_lines(lines):
    """(index, key, table) of every `key = value` line."""
    out, table = [], ""
    for i, line in enumerate(lines):
        if line.startswith("["):
            table = line.strip("[]")
        m = KEY_LINE.match(line)
        if m:
            out.append((i, m.group(1), table))
    return out


def corpus(name, text, rng):
    """Yields (file name, content bytes, kind, expectation, key)."""
    base = strip(text)
    lines = base.splitlines()
    keys = key_lines(lines)
    n = 0

    def fname(kind):
        nonlocal n
        n += 1
        return f"{name}-{n:03}-{kind}.toml"

    for _ in range(PER_KIND):
        cut = rng.randrange(1, len(base))
        yield fname("truncated"), base[:cut].encode(), "truncated", "any", "-"
    for value, expect in HOSTILE:
        i, key, _ = rng.choice(keys)
        mutated = lines[:i] + [f"{key} = {value}"] + lines[i + 1 :]
        yield fname("value"), ("\n".join(mutated) + "\n").encode(), "value", expect, key
    for _ in range(PER_KIND // 2):
        i, key, _ = rng.choice(keys)
        mutated = lines[: i + 1] + [lines[i]] + lines[i + 1 :]
        yield fname("duplicate"), ("\n".join(mutated) + "\n").encode(), "duplicate", "reject", key
    for _ in range(PER_KIND // 2):
        i, key, _ = rng.choice(keys)
        bad = key + "_typo"
        mutated = lines[:i] + [lines[i].replace(key, bad, 1)] + lines[i + 1 :]
        yield fname("unknown-key"), ("\n".join(mutated) + "\n").encode(), "unknown-key", "reject", bad
    headers = [i for i, l in enumerate(lines) if l.startswith("[")]
    for _ in range(PER_KIND // 2):
        i = rng.choice(headers)
        mutated = lines[:i] + [lines[i].rstrip("]")] + lines[i + 1 :]
        yield fname("header"), ("\n".join(mutated) + "\n").encode(), "header", "reject", "-"
    for _ in range(PER_KIND):
        data = bytearray(base.encode())
        for _ in range(rng.randrange(1, 5)):
            data[rng.randrange(len(data))] = rng.randrange(256)
        yield fname("bytes"), bytes(data), "bytes", "any", "-"


def main():
    rng = random.Random(SEED)
    if os.path.isdir(OUT):
        shutil.rmtree(OUT)
    os.makedirs(OUT)
    manifest = ["# file\tbinary\tkind\texpect\tkey"]
    for name, path in SOURCES.items():
        with open(path, encoding="utf-8") as f:
            text = f.read()
        for fn, data, kind, expect, key in corpus(name, text, rng):
            with open(os.path.join(OUT, fn), "wb") as f:
                f.write(data)
            manifest.append(f"{fn}\t{name}\t{kind}\t{expect}\t{key}")
    with open(os.path.join(OUT, "MANIFEST.tsv"), "w", encoding="utf-8") as f:
        f.write("\n".join(manifest) + "\n")
    print(f"{len(manifest) - 1} files in {OUT}")


if __name__ == "__main__":
    main()
