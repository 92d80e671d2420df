#!/usr/bin/env bash
# Times `dossier validate` on a generated manifest whose matrices expand to N stages
# (default 20,000): a fleet of N/2 seeded runs and N/2 evaluations, each evaluation naming its
# run through `out()`, plus splits and an audit over the whole fleet.
#
#   bash bench/validate-scale.sh [N]
#
# Uses hyperfine when it is installed (apt-get install hyperfine), else repeats `dossier
# validate` five times and reports each wall time (python3 does the arithmetic); peak memory comes from /usr/bin/time when
# present.
set -euo pipefail
n=${1:-20000}
half=$((n / 2))
repo=$(cd "$(dirname "$0")/.." && pwd)
cargo build --release --quiet --manifest-path "$repo/Cargo.toml"
bin="$repo/target/release/dossier"
dir=$(mktemp -d)
[ -n "${KEEP:-}" ] || trap 'rm -rf "$dir"' EXIT
echo "project: $dir"
mkdir -p "$dir/manifests"
cat > "$dir/dossier.yaml" <<YAML
dossier: 1
project: scale
version: "1"
include: [manifests/*.yaml]
YAML
seeds=$(seq -s, 1 "$half")
cat > "$dir/manifests/fleet.yaml" <<YAML
splits:
  episodes: {range: [0, 130], size: 130}
  forget: {sample: {from: episodes, n: 30, seed: 7}}
  retain: {minus: [episodes, forget], disjoint_from: [forget]}
runs:
  retrain:
    matrix: {seed: [$seeds]}
    cmd: toybc train --episodes {{ split("retain") }} --seed {{ seed }} --out {{ outs.model }}
    outs: {model: "runs/retrain/s{{ seed }}/model.json"}
    params: {steps: 2000}
    status: exploratory
  eval:
    matrix: {seed: [$seeds]}
    cmd: toybc losses --model {{ out("retrain@seed=" ~ seed, "model") }} --out {{ outs.losses }}
    outs: {losses: "runs/retrain/s{{ seed }}/losses.json"}
    status: exploratory
audits:
  fleet-summary:
    kind: summary
    values: out("eval@*", "losses")
YAML
echo "manifest: $(wc -c < "$dir/manifests/fleet.yaml") bytes, $n stages (+1 audit)"
"$bin" -C "$dir" validate
if command -v hyperfine >/dev/null; then
  hyperfine --warmup 1 --runs 10 "$bin -C $dir validate"
else
  for i in 1 2 3 4 5; do
    start=$(date +%s.%N)
    "$bin" -C "$dir" validate >/dev/null
    end=$(date +%s.%N)
    echo "run $i: $(python3 -c "print(f'{$end - $start:.3f}')") s"
  done
fi
if [ -x /usr/bin/time ]; then
  /usr/bin/time -f "peak RSS: %M KiB, wall %e s" "$bin" -C "$dir" validate >/dev/null
fi
