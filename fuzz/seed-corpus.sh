#!/usr/bin/env bash
# Copies the example manifests into fuzz/corpus/loader/ as the seed corpus, writes small tars
# (ustar, GNU with a long name, gzipped) of a tiny bag into fuzz/corpus/verify/, and packs the
# example campaign (the repository root) into a release that fuzz/release-seeds.py turns into
# bag descriptions in fuzz/corpus/semantic/.
# The corpus directory is git-ignored; run this before fuzzing (fuzz/run.sh does).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
dest="$repo/fuzz/corpus/loader"
mkdir -p "$dest"
n=0
for f in "$repo"/dossier.yaml "$repo"/manifests/*.yaml "$repo"/src/cli/scaffold/*.yaml; do
    [ -f "$f" ] || continue
    # Prefix with the directory name so same-named files (dossier.yaml) do not collide.
    name="$(basename "$(dirname "$f")")-$(basename "$f")"
    cp "$f" "$dest/$name"
    n=$((n + 1))
done
echo "copied $n seed files into $dest ($(ls "$dest" | wc -l) files in the corpus)"

# The `verify` target: a tiny bag in three container flavours.
vdest="$repo/fuzz/corpus/verify"
mkdir -p "$vdest"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
bag="$tmp/t-1"
long="$bag/data/$(printf 'd%.0s' $(seq 1 120))"
mkdir -p "$bag/data/prereg" "$long"
printf 'BagIt-Version: 1.0\nTag-File-Character-Encoding: UTF-8\n' > "$bag/bagit.txt"
printf 'dossier: 1\nproject: t\nversion: "1"\ninclude: []\n' > "$bag/data/dossier.yaml"
printf '# plan\n' > "$bag/data/prereg/plan.md"
printf 'x\n' > "$long/f.txt"
(cd "$bag" && find data -type f | sort | xargs sha256sum > manifest-sha256.txt)
(cd "$bag" && find data -type f | sort | xargs sha512sum > manifest-sha512.txt)
printf 'Payload-Oxum: 0.0\n' > "$bag/bag-info.txt"
(cd "$bag" && sha256sum bagit.txt bag-info.txt manifest-sha256.txt manifest-sha512.txt > tagmanifest-sha256.txt)
tar --format=gnu --owner=0 --group=0 -cf "$vdest/gnu.tar" -C "$tmp" t-1
tar --format=pax --owner=0 --group=0 -cf "$vdest/pax.tar" -C "$tmp" t-1
gzip -9 -n -c "$vdest/gnu.tar" > "$vdest/gnu.tar.gz"
echo "wrote $(ls "$vdest" | wc -l) archives into $vdest"

# The `semantic` target: the example campaign's own release, as bag descriptions. Packing needs
# the campaign's outputs (`runs/`, made by `dossier run`); without them the target starts from
# whatever fuzz/corpus/semantic/ already holds.
sdest="$repo/fuzz/corpus/semantic"
mkdir -p "$sdest"
(cd "$repo" && cargo build --release --quiet)
dossier="$repo/target/release/dossier"
if "$dossier" -C "$repo" pack --out "$tmp/release.tar" > "$tmp/pack.log" 2>&1 ||
    "$dossier" -C "$repo" pack --allow-stale --allow-findings --out "$tmp/release.tar" \
        > "$tmp/pack.log" 2>&1; then
    python3 "$repo/fuzz/release-seeds.py" "$tmp/release.tar" "$sdest"
else
    echo "warning: \`dossier pack\` refused the example campaign, so fuzz/corpus/semantic/ gets no seeds:" >&2
    tail -n 5 "$tmp/pack.log" >&2
    echo "  = hint: run \`cargo run --release -- run\` at the repository root first" >&2
fi
echo "$(ls "$sdest" | wc -l) files in $sdest"
