#!/usr/bin/env bash
# Seeds the corpus and runs the fuzz targets `loader`, `verify` and `semantic` for N seconds in
# all (default 30): `semantic` gets half (rounded up), `loader` and `verify` a quarter each
# (60 s: 15/15/30). Exits non-zero if the fuzzer finds a crash (panic), a hang or an
# out-of-memory input; the offending input is left in fuzz/artifacts/TARGET/.
#
# Usage: bash fuzz/run.sh [SECONDS]
#
# Works on stable Rust: `--sanitizer none` drops AddressSanitizer, which cargo-fuzz would
# otherwise turn on with the nightly-only `-Zsanitizer=address`. Coverage instrumentation
# (`-Cpasses=sancov-module`) is stable, so the fuzzing is still coverage-guided.
set -euo pipefail

seconds="${1:-30}"
case "$seconds" in
    '' | *[!0-9]*) echo "usage: $0 [SECONDS]  (got '$seconds')" >&2; exit 2 ;;
esac

if ! command -v cargo-fuzz > /dev/null 2>&1; then
    echo "error: cargo-fuzz is not on PATH; install it with: cargo install cargo-fuzz --locked" >&2
    exit 1
fi

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"

bash fuzz/seed-corpus.sh

semantic_s=$(( (seconds + 1) / 2 ))
other_s=$(( (seconds - semantic_s) / 2 ))
[ "$semantic_s" -ge 1 ] || semantic_s=1
[ "$other_s" -ge 1 ] || other_s=1

# All targets are built first, so the time budget is spent fuzzing, not compiling.
for target in loader verify semantic; do
    cargo fuzz build --fuzz-dir fuzz --sanitizer none "$target"
done

# -timeout: any single input taking over 10 s counts as a hang (manifests parse in
# microseconds; archives are capped at a few MiB inside the `verify` and `semantic` targets; a
# whole release with --recompute takes a few seconds in the instrumented build).
# -max_len: the `semantic` seeds are bag descriptions of a release (about 1.4 MB), over the
# 1 MiB libFuzzer would otherwise cut every input to. Its inputs are that large, so its grown
# corpus (some 200 MB a minute) is not kept: libFuzzer writes new inputs into the first corpus
# directory, here a temporary one, and only reads the seeds in fuzz/corpus/semantic/ (a kept
# corpus would also be re-run input by input, seconds each, at every start).
grown="$(mktemp -d)"
trap 'rm -rf "$grown"' EXIT
for target in loader verify semantic; do
    each=$other_s
    corpus=("fuzz/corpus/$target")
    extra=()
    if [ "$target" = semantic ]; then
        each=$semantic_s
        corpus=("$grown" "fuzz/corpus/semantic")
        extra=(-max_len=2097152)
    fi
    if cargo fuzz run --fuzz-dir fuzz --sanitizer none "$target" "${corpus[@]}" -- \
        -max_total_time="$each" -timeout=10 "${extra[@]}"; then
        echo "fuzz/run.sh: $target: no crash in ${each}s"
    else
        status=$?
        echo "fuzz/run.sh: $target: the fuzzer failed (exit $status); crashing inputs:" >&2
        ls -l "fuzz/artifacts/$target/" >&2 || true
        exit "$status"
    fi
done
