#!/usr/bin/env bash
# `dossier verify` against `sha512sum` of the same archive, in one run:
#
#   bash bench/verify.sh [GIB]        (default: 1)
#
# Packs a project whose payload holds a GIB GiB file of random bytes (a `release.include`
# match), then times `dossier verify ARCHIVE` (one streaming pass: sha256 and sha512 of every
# file, the BagIt and semantic checks) against `sha512sum ARCHIVE` (one hash of the same
# bytes), with hyperfine when present (warm page cache for both), and prints the ratio
# dossier/sha512sum. Target: at most 1.2.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
cargo build --release --quiet --manifest-path "$repo/Cargo.toml"
bin="$repo/target/release/dossier"
gib="${1:-1}"
case "$gib" in '' | *[!0-9]*) echo "usage: $0 [GIB]" >&2; exit 2 ;; esac
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
p="$work/project"
mkdir -p "$p/manifests" "$p/big"
printf 'dossier: 1\nproject: bench\nversion: "1"\ninclude: [manifests/*.yaml]\n' > "$p/dossier.yaml"
printf 'release:\n  include: ["big/*"]\n' > "$p/manifests/main.yaml"
head -c "$((gib << 30))" /dev/urandom > "$p/big/payload.bin"
SOURCE_DATE_EPOCH=1700000000 "$bin" -C "$p" pack --out "$work/bench-1.tar" > /dev/null 2>&1
rm -rf "$p"
archive="$work/bench-1.tar"
"$bin" verify "$archive" 2> /dev/null || { echo "the benchmark archive does not verify" >&2; "$bin" verify "$archive"; exit 1; }
echo "archive: $(du -h "$archive" | cut -f1), $(nproc) cores"

if command -v hyperfine > /dev/null 2>&1; then
  hyperfine --warmup 1 --runs 5 --export-json "$work/h.json" \
    -n sha512sum "sha512sum $archive" \
    -n "dossier verify" "$bin verify $archive"
  python3 - "$work/h.json" <<'PY'
import json, sys
r = {x["command"]: x["mean"] for x in json.load(open(sys.argv[1]))["results"]}
print(f"ratio dossier verify / sha512sum: {r['dossier verify'] / r['sha512sum']:.2f} (target <= 1.2)")
PY
else
  echo "hyperfine not found; timing one run of each (warm cache)"
  sha512sum "$archive" > /dev/null
  t() { local s e; s=$(date +%s.%N); "$@" > /dev/null 2>&1; e=$(date +%s.%N); echo "$e - $s" | bc; }
  a=$(t sha512sum "$archive"); b=$(t "$bin" verify "$archive")
  echo "sha512sum ${a}s, dossier verify ${b}s"
  python3 -c "import sys; print(f'ratio dossier verify / sha512sum: {float(sys.argv[2]) / float(sys.argv[1]):.2f} (target <= 1.2)')" "$a" "$b"
fi
