#!/usr/bin/env bash
# The executor's overheads against its peers, measured in one run:
#
#   bash bench/noop.sh [N ...]        (default: 1000 5000)
#
# For each N it generates N independent copy stages (`cp in/K.txt out/K.txt`) three ways —
# a dossier project, a build.ninja and a dvc.yaml — and reports:
#   - no-op time: `dossier status`, `dossier run` with nothing stale, `ninja`, `dvc status`,
#     as ratios dossier/ninja and dvc/dossier;
#   - first-run overhead per stage beyond the command itself: (dossier first run - ninja first
#     run) / N, both with -j 2 (ninja's own overhead is well under a millisecond per edge);
#   - hashing a 1 GiB file: `dossier` (via a one-stage project whose dependency is the file,
#     status with an empty stat cache and no freshness snapshot) against `b3sum`.
# ninja (Debian `ninja-build`), hyperfine, b3sum and dvc (`pip install dvc`) are used when
# present; a missing one is skipped with a message.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
cargo build --release --quiet --manifest-path "$repo/Cargo.toml"
bin="$repo/target/release/dossier"
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(1000 5000)
have() { command -v "$1" >/dev/null 2>&1; }
have hyperfine || { echo "hyperfine is required (apt-get install hyperfine)"; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

mean() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["results"][0]["mean"])' "$1"; }
ratio() { python3 -c 'import sys; print(f"{float(sys.argv[1]) / float(sys.argv[2]):.2f}")' "$1" "$2"; }
ms() { python3 -c 'import sys; print(f"{float(sys.argv[1]) * 1000:.1f} ms")' "$1"; }

for n in "${sizes[@]}"; do
  echo "== N = $n"
  d="$work/dossier-$n"
  mkdir -p "$d/manifests" "$d/in"
  for k in $(seq 1 "$n"); do echo "input $k" > "$d/in/$k.txt"; done
  printf 'dossier: 1\nproject: bench\nversion: "1"\ninclude: [manifests/*.yaml]\n' > "$d/dossier.yaml"
  {
    echo "runs:"
    echo "  copy:"
    echo "    matrix: {k: [$(seq -s, 1 "$n")]}"
    echo '    cmd: cp {{ deps[0] }} {{ outs.o }}'
    echo '    deps: ["in/{{ k }}.txt"]'
    echo '    outs: {o: "out/{{ k }}.txt"}'
    echo "    status: exploratory"
  } > "$d/manifests/copy.yaml"
  nj="$work/ninja-$n"
  mkdir -p "$nj"
  cp -r "$d/in" "$nj/"
  {
    echo "rule cp"
    echo "  command = cp \$in \$out"
    for k in $(seq 1 "$n"); do echo "build out/$k.txt: cp in/$k.txt"; done
  } > "$nj/build.ninja"

  # First runs.
  start=$(date +%s.%N); "$bin" -C "$d" run -j 2 -q; end=$(date +%s.%N)
  dossier_first=$(python3 -c "print($end - $start)")
  echo "dossier first run: $(ms "$dossier_first")"
  if have ninja; then
    start=$(date +%s.%N); ninja -C "$nj" -j 2 >/dev/null; end=$(date +%s.%N)
    ninja_first=$(python3 -c "print($end - $start)")
    echo "ninja first run:   $(ms "$ninja_first")"
    python3 -c "print(f'first-run overhead per stage beyond the command: {($dossier_first - $ninja_first) / $n * 1000:.2f} ms (target < 5 ms)')"
  fi

  # No-ops.
  hyperfine -N --warmup 2 --runs 10 --export-json "$work/status.json" "$bin -C $d status" >/dev/null
  hyperfine -N --warmup 2 --runs 10 --export-json "$work/run.json" "$bin -C $d run -q" >/dev/null
  st=$(mean "$work/status.json"); rn=$(mean "$work/run.json")
  echo "dossier status (no-op): $(ms "$st")"
  echo "dossier run (no-op):    $(ms "$rn")"
  if have ninja; then
    hyperfine -N --warmup 2 --runs 10 --export-json "$work/ninja.json" "ninja -C $nj" >/dev/null
    nn=$(mean "$work/ninja.json")
    echo "ninja (no-op):          $(ms "$nn")"
    echo "ratio dossier status / ninja: $(ratio "$st" "$nn")  (target <= 2)"
    echo "ratio dossier run / ninja:    $(ratio "$rn" "$nn")  (target <= 2)"
  else
    echo "ninja not installed (apt-get install ninja-build): skipped"
  fi
  if have dvc; then
    dv="$work/dvc-$n"
    mkdir -p "$dv"; cp -r "$d/in" "$dv/"
    (
      cd "$dv"
      git init -q . && dvc init -q --no-scm 2>/dev/null || dvc init -q --no-scm
      {
        echo "stages:"
        for k in $(seq 1 "$n"); do
          printf '  c%s:\n    cmd: cp in/%s.txt out/%s.txt\n    deps: [in/%s.txt]\n    outs: [out/%s.txt]\n' "$k" "$k" "$k" "$k" "$k"
        done
      } > dvc.yaml
      mkdir -p out
      for k in $(seq 1 "$n"); do cp "in/$k.txt" "out/$k.txt"; done
      dvc commit -f -q >/dev/null 2>&1
    )
    hyperfine -N --warmup 1 --runs 3 --export-json "$work/dvc.json" "dvc status --cd $dv" >/dev/null 2>&1 \
      || hyperfine --warmup 1 --runs 3 --export-json "$work/dvc.json" "cd $dv && dvc status" >/dev/null
    dvm=$(mean "$work/dvc.json")
    echo "dvc status (no-op):     $(ms "$dvm")"
    echo "ratio dvc status / dossier status: $(ratio "$dvm" "$st")  (target >= 100)"
  else
    echo "dvc not installed (pip install dvc): skipped"
  fi
done

echo "== hashing a 1 GiB file"
h="$work/hash"
mkdir -p "$h/manifests"
head -c $((1 << 30)) /dev/urandom > "$h/big.bin"
sync  # let writeback of the new file finish before anything is timed
printf 'dossier: 1\nproject: bench\nversion: "1"\ninclude: [manifests/*.yaml]\n' > "$h/dossier.yaml"
printf 'runs:\n  use:\n    cmd: "true"\n    deps: [big.bin]\n    status: exploratory\n' > "$h/manifests/m.yaml"
"$bin" -C "$h" status >/dev/null 2>&1
hyperfine -N --warmup 2 --runs 10 --prepare "rm -f $h/.dossier/stat-cache.msgpack $h/.dossier/fresh.msgpack" \
  --export-json "$work/dhash.json" "$bin -C $h status" >/dev/null
dh=$(mean "$work/dhash.json")
echo "dossier (status, cold stat cache): $(ms "$dh")"
if have b3sum; then
  hyperfine -N --warmup 2 --runs 10 --export-json "$work/b3.json" "b3sum $h/big.bin" >/dev/null
  bh=$(mean "$work/b3.json")
  echo "b3sum:                             $(ms "$bh")"
  echo "speed dossier / b3sum: $(ratio "$bh" "$dh")  (target >= 0.9)"
else
  echo "b3sum not installed (apt-get install b3sum): skipped"
fi
