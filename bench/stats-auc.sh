#!/usr/bin/env bash
# `dossier stats auc` with a stratified bootstrap against numpy + scikit-learn:
#
#   bash bench/stats-auc.sh [N] [RESAMPLES]        (default: 10000 2000)
#
# Generates N member and N non-member scores deterministically (a Park–Miller generator in
# awk, six decimals, so there are ties), then times, in one run,
#   dossier stats auc --members @m --nonmembers @n --bootstrap R --seed 1 --level 0.95 --json
# (release build) against bench/stats_auc_peer.py doing the same bootstrap with numpy and
# sklearn.metrics.roc_auc_score, and reports the ratio. Peak RSS comes from /usr/bin/time -v;
# dossier's is also measured at 10 N to show that memory grows linearly with the input.
# hyperfine is used when present, else a loop over `date +%s%N`; the Python side is skipped,
# with a message, when numpy or scikit-learn is missing.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
n=${1:-10000}
resamples=${2:-2000}
cargo build --release --quiet --manifest-path "$repo/Cargo.toml"
bin="$repo/target/release/dossier"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
have() { command -v "$1" >/dev/null 2>&1; }

# Park–Miller minimal standard (x ← 16807·x mod 2^31 − 1) is exact in awk's doubles, so the
# same scores come out on every machine. A score is the mean of three uniforms; members are
# shifted by `shift` (a member-like score is higher).
gen() { # count seed shift
  awk -v count="$1" -v x="$2" -v shift="$3" 'BEGIN {
    m = 2147483647
    for (i = 0; i < count; i++) {
      s = 0
      for (j = 0; j < 3; j++) { x = (16807 * x) % m; s += x / m }
      printf "%.6f\n", s / 3 + shift
    }
  }'
}
gen "$n" 12345 0.05 > "$work/m.txt"
gen "$n" 67890 0 > "$work/n.txt"
gen $((10 * n)) 13579 0.05 > "$work/m10.txt"
gen $((10 * n)) 24680 0 > "$work/n10.txt"

dossier_cmd="$bin stats auc --members @$work/m.txt --nonmembers @$work/n.txt --bootstrap $resamples --seed 1 --level 0.95 --json"
peer_cmd="python3 $repo/bench/stats_auc_peer.py $work/m.txt $work/n.txt $resamples 1"
peer=1
if ! python3 -c 'import numpy, sklearn' >/dev/null 2>&1; then
  echo "numpy or scikit-learn is missing (pip install numpy scikit-learn): skipping the Python side"
  peer=0
fi
# OPENBLAS_CORETYPE/OPENBLAS_L2_SIZE slow a current numpy on some machines; unset them for the
# peer only.
peer_env="env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE"

echo "== $n members, $n non-members, $resamples bootstrap resamples"
echo "dossier: $($dossier_cmd | tr -d ' \n')"
[ "$peer" = 1 ] && echo "numpy+sklearn: $($peer_env $peer_cmd)"

# Mean wall time in seconds of a command, over `runs` runs.
mean_time() { # runs command...
  local runs=$1; shift
  if have hyperfine; then
    hyperfine --style none --warmup 1 --runs "$runs" --export-json "$work/t.json" "$*" >/dev/null
    python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["results"][0]["mean"])' "$work/t.json"
  else
    local start end
    "$@" >/dev/null
    start=$(date +%s%N)
    for _ in $(seq "$runs"); do "$@" >/dev/null; done
    end=$(date +%s%N)
    awk -v a="$start" -v b="$end" -v r="$runs" 'BEGIN { printf "%.6f\n", (b - a) / r / 1e9 }'
  fi
}
peak_rss() { # command... → peak RSS in MiB
  if [ -x /usr/bin/time ]; then
    /usr/bin/time -v "$@" 2>&1 >/dev/null | awk '/Maximum resident set size/ { printf "%.1f MiB\n", $NF / 1024 }'
  else
    echo "unknown (/usr/bin/time missing)"
  fi
}

# dossier resamples on every core (each resample from its own stream, so the bytes are the
# same); it is also timed on one thread, for a like-for-like ratio against single-threaded
# Python.
t_dossier=$(mean_time 10 $dossier_cmd)
t_dossier1=$(mean_time 10 env RAYON_NUM_THREADS=1 $dossier_cmd)
printf 'dossier (%d threads)  %8.3f s   peak RSS %s\n' "$(nproc)" "$t_dossier" "$(peak_rss $dossier_cmd)"
printf 'dossier (1 thread)   %8.3f s\n' "$t_dossier1"
if [ "$peer" = 1 ]; then
  t_peer=$(mean_time 3 $peer_env $peer_cmd)
  printf 'numpy+sklearn        %8.3f s   peak RSS %s\n' "$t_peer" "$(peak_rss $peer_env $peer_cmd)"
  awk -v a="$t_peer" -v b="$t_dossier" -v c="$t_dossier1" 'BEGIN {
    printf "ratio numpy+sklearn / dossier: %.1fx (%.1fx on one thread; target: at least 20x)\n", a / b, a / c }'
fi
printf 'dossier at %d + %d scores: peak RSS %s (memory linear in the input)\n' $((10 * n)) $((10 * n)) \
  "$(peak_rss "$bin" stats auc --members "@$work/m10.txt" --nonmembers "@$work/n10.txt" --bootstrap "$resamples" --seed 1 --level 0.95 --json)"
