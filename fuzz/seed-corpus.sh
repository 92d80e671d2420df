#!/usr/bin/env bash
# Copies the example manifests into fuzz/corpus/loader/ as the seed corpus.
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
