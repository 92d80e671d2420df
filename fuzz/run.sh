#!/usr/bin/env bash
# Seeds the corpus and runs the fuzz targets `loader` and `verify` for N seconds in all
# (default 30; each target gets half). Exits non-zero if the fuzzer finds a crash (panic), a
# hang or an out-of-memory input; the offending input is left in fuzz/artifacts/TARGET/.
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

each=$(( seconds / 2 ))
[ "$each" -ge 1 ] || each=1

# Both targets are built first, so the time budget is spent fuzzing, not compiling.
cargo fuzz build --fuzz-dir fuzz --sanitizer none loader
cargo fuzz build --fuzz-dir fuzz --sanitizer none verify

# -timeout: any single input taking over 10 s counts as a hang (manifests parse in
# microseconds; archives are capped at a few MiB inside the `verify` target).
for target in loader verify; do
    if cargo fuzz run --fuzz-dir fuzz --sanitizer none "$target" "fuzz/corpus/$target" -- \
        -max_total_time="$each" -timeout=10; then
        echo "fuzz/run.sh: $target: no crash in ${each}s"
    else
        status=$?
        echo "fuzz/run.sh: $target: the fuzzer failed (exit $status); crashing inputs:" >&2
        ls -l "fuzz/artifacts/$target/" >&2 || true
        exit "$status"
    fi
done
