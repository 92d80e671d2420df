#!/usr/bin/env python3
"""Converts a release (a tar written by `dossier pack`) into seeds for the `semantic` fuzz target.

Usage: python3 fuzz/release-seeds.py RELEASE.tar OUTDIR

A seed is a bag description: entries `u16 LE path length, path, u32 LE content length, content`,
paths relative to the bag's `data/`, and one entry `@bag-info` holding the release's
`bag-info.txt` lines that the target does not compute itself (it writes `External-Identifier`,
`Dossier-Ledger-Head` and `Payload-Oxum`). Control files (what verify's semantic checks read)
come first, so the target's caps never drop them. Three seeds are written:

- `release-whole`: every payload file; a non-control file over 64 KiB is cut to its first
  4 KiB (the lock then disagrees about it);
- `release-small`: without the non-control files over 64 KiB (the lock then misses them);
- `release-control`: the control files alone.

Standard library only (`tarfile`, `struct`).
"""

import os
import struct
import sys
import tarfile

BIG = 64 << 10
CUT = 4 << 10
COMPUTED = {"external-identifier", "dossier-ledger-head", "payload-oxum"}


def is_control(rel):
    return (
        rel in ("dossier.ledger", "dossier.lock")
        or rel.startswith(("records/", "results/audits/", "templates/", ".dossier/"))
        or rel.endswith((".yaml", ".yml", ".tex", ".tex.json"))
    )


def entry(path, content):
    p = path.encode("utf-8")
    return struct.pack("<H", len(p)) + p + struct.pack("<I", len(content)) + content


def main(argv):
    if len(argv) != 3:
        sys.stderr.write("usage: release-seeds.py RELEASE.tar OUTDIR\n")
        return 2
    release, outdir = argv[1], argv[2]
    payload = {}
    bag_info = b""
    with tarfile.open(release) as tar:
        for m in tar:
            if not m.isfile():
                continue
            parts = m.name.split("/", 1)
            if len(parts) != 2:
                continue
            rel = parts[1]
            data = tar.extractfile(m).read()
            if rel == "bag-info.txt":
                bag_info = data
            elif rel.startswith("data/"):
                payload[rel[len("data/"):]] = data
    extra = b"".join(
        line + b"\n"
        for line in bag_info.splitlines()
        if line.split(b":", 1)[0].strip().decode("utf-8", "replace").lower() not in COMPUTED
    )
    order = sorted(payload, key=lambda r: (not is_control(r), r.encode("utf-8")))
    seeds = {"release-whole": [], "release-small": [], "release-control": []}
    for rel in order:
        data = payload[rel]
        control = is_control(rel)
        seeds["release-whole"].append((rel, data if control or len(data) <= BIG else data[:CUT]))
        if control or len(data) <= BIG:
            seeds["release-small"].append((rel, data))
        if control:
            seeds["release-control"].append((rel, data))
    os.makedirs(outdir, exist_ok=True)
    for name, entries in seeds.items():
        blob = entry("@bag-info", extra) + b"".join(entry(r, d) for r, d in entries)
        with open(os.path.join(outdir, name), "wb") as f:
            f.write(blob)
        print(f"{name}: {len(entries)} payload files, {len(blob)} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
