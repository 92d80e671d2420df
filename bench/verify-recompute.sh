#!/usr/bin/env bash
# Peak resident memory of `dossier verify --recompute` on a release with a large artifact:
#
#   bash bench/verify-recompute.sh [GIB]        (default: 1)
#
# Copies the example campaign (the repository root; run `cargo run --release -- run` first, so
# that it packs), adds a GIB GiB file of random bytes as a released artifact (a
# `release.include` match), packs it, then measures the peak resident set (GNU time's `%M`) of
# `dossier verify --recompute` (every audit recomputed, every table re-rendered), of plain
# `dossier verify`, and of the peer `sha512sum` over the same archive, and prints the ratios.
# Target: `verify --recompute` under 64 MiB, whatever the size of the artifact.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
gib="${1:-1}"
case "$gib" in '' | *[!0-9]*) echo "usage: $0 [GIB]" >&2; exit 2 ;; esac
[ -x /usr/bin/time ] || { echo "GNU time (/usr/bin/time) is needed to measure memory" >&2; exit 1; }
cargo build --release --quiet --manifest-path "$repo/Cargo.toml"
bin="$repo/target/release/dossier"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
p="$work/project"
mkdir -p "$p"
# The campaign as it stands, without the build tree and the repository's own history.
tar -C "$repo" --exclude=./target --exclude=./.git --exclude=./fuzz --exclude='./*.tar' -cf - . | tar -C "$p" -xf -
# The campaign's own program is an output its lock records (built into target/release/).
while read -r out; do
  mkdir -p "$p/$(dirname "$out")" && cp -p "$repo/$out" "$p/$out"
done < <(python3 -c 'import json,sys; l=json.load(open(sys.argv[1])); print("\n".join(sorted({o["path"] for e in l["stages"].values() for o in e["outs"].values() if o["path"].startswith("target/")})))' "$repo/dossier.lock")
mkdir -p "$p/big"
printf 'release:\n  include: ["big/*"]\n' > "$p/manifests/zz-bench-release.yaml"
head -c "$((gib << 30))" /dev/urandom > "$p/big/checkpoint.bin"
SOURCE_DATE_EPOCH=1700000000 "$bin" -C "$p" pack --out "$work/bench-1.tar" > /dev/null 2> "$work/pack.log" \
  || { cat "$work/pack.log" >&2; echo "the example campaign does not pack: run \`cargo run --release -- run\` first" >&2; exit 1; }
rm -rf "$p"
archive="$work/bench-1.tar"
echo "archive: $(du -h "$archive" | cut -f1) ($gib GiB artifact), $(nproc) cores"

rss() { # peak RSS in KiB of a command, which must succeed
  /usr/bin/time -f %M -o "$work/rss" "$@" > /dev/null 2> "$work/err" || { cat "$work/err" >&2; exit 1; }
  cat "$work/rss"
}
peer=$(rss sha512sum "$archive")
plain=$(rss "$bin" verify "$archive")
recompute=$(rss "$bin" verify --recompute "$archive")
python3 - "$peer" "$plain" "$recompute" <<'PY'
import sys
peer, plain, rec = (int(x) / 1024 for x in sys.argv[1:])
print(f"peak RSS: sha512sum {peer:.1f} MiB, dossier verify {plain:.1f} MiB, dossier verify --recompute {rec:.1f} MiB")
print(f"ratio verify --recompute / verify: {rec / plain:.2f}; verify --recompute / sha512sum: {rec / peer:.1f}")
print(f"verify --recompute: {rec:.1f} MiB (target < 64 MiB): {'ok' if rec < 64 else 'OVER'}")
PY
