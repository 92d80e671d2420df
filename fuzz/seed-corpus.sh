#!/usr/bin/env bash
# Copies the example manifests into fuzz/corpus/loader/ as the seed corpus, and writes small
# tars (ustar, GNU with a long name, gzipped) of a tiny bag into fuzz/corpus/verify/.
# The corpus directory is git-ignored; run this before fuzzing (fuzz/run.sh does).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
dest="$repo/fuzz/corpus/loader"
mkdir -p "$dest"
n=0
for f in "$repo"/dossier.yaml "$repo"/manifests/*.yaml "$repo"/src/scaffold/*.yaml; do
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
