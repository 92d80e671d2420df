#!/usr/bin/env bash
# The Slurm executor's controller overhead:
#
#   bash bench/slurm.sh [N]        (default: 200)
#
# Generates N trivial independent stages (`echo K > out/K.txt`) and runs them twice from
# scratch: through Slurm (`dossier run --executor slurm`; the cluster `SLURM_CONF` names, else
# a private single-node one started with `.ci/slurm-up.sh` and stopped afterwards) and with
# the local executor (`-j` = the number of cores). Reports:
#   - the controller's CPU time per job: its own (user + sys of the `dossier run` process),
#     and with the Slurm commands it ran (`sbatch`, `squeue`, …); the jobs themselves run
#     under slurmd and are not counted;
#   - wall time through Slurm against the local executor, as a ratio, and against the peer:
#     the same N jobs submitted bare (`sbatch --wrap 'echo K > out/K.txt'`, then `squeue`
#     polled every 0.2 s until none is left), which is what the cluster itself costs.
# The controller's CPU is sampled from /proc every 20 ms while it runs (clock ticks of
# 1/CLK_TCK s), so the last sample misses at most 20 ms of its exit.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
n=${1:-200}
cargo build --release --quiet --manifest-path "$repo/Cargo.toml"
bin="$repo/target/release/dossier"
work=$(mktemp -d)
cluster=""
cleanup() {
  [ -z "$cluster" ] || bash "$repo/.ci/slurm-down.sh" "$cluster" || true
  rm -rf "$work"
}
trap cleanup EXIT
if [ -z "${SLURM_CONF:-}" ]; then
  cluster=$(bash "$repo/.ci/slurm-up.sh")
  export SLURM_CONF=$cluster
fi

project() {
  local d=$1
  mkdir -p "$d/manifests"
  printf 'dossier: 1\nproject: bench\nversion: "1"\ninclude: [manifests/*.yaml]\n' > "$d/dossier.yaml"
  {
    echo "runs:"
    echo "  trivial:"
    echo "    matrix: {k: [$(seq -s, 1 "$n")]}"
    echo '    cmd: echo {{ k }} > {{ outs.x }}'
    echo '    outs: {x: "out/{{ k }}.txt"}'
    echo "    status: exploratory"
  } > "$d/manifests/main.yaml"
  "$bin" -C "$d" validate > /dev/null
}

now() { date +%s.%N; }
ticks=$(getconf CLK_TCK)

# Runs `dossier ARGS` in the background and samples its CPU (self, and reaped children) from
# /proc/PID/stat until it exits; prints "wall self children" in seconds.
measure() {
  local start end pid self=0 children=0 stat fields
  start=$(now)
  "$bin" "$@" 2> "$work/stderr" &
  pid=$!
  while stat=$(cat "/proc/$pid/stat" 2>/dev/null); do
    # Fields after the command name (which is in parentheses): utime is the 12th, stime the
    # 13th, cutime the 14th, cstime the 15th; a zombie's line still holds them.
    fields=${stat##*) }
    read -r -a f <<< "$fields"
    self=$(( f[11] + f[12] ))
    children=$(( f[13] + f[14] ))
    [ "${f[0]}" = "Z" ] && break
    sleep 0.02
  done
  wait "$pid" || { echo "dossier $* failed:"; tail -n 20 "$work/stderr"; exit 1; }
  end=$(now)
  python3 -c 'import sys; s, e, a, b, t = map(float, sys.argv[1:]); print(f"{e - s:.3f} {a / t:.3f} {b / t:.3f}")' \
    "$start" "$end" "$self" "$children" "$ticks"
}

echo "== $n trivial stages through Slurm (SLURM_CONF=$SLURM_CONF; $(sinfo -h -o '%c CPUs, node %n' | head -n 1))"
project "$work/slurm"
read -r s_wall s_self s_children <<< "$(measure -C "$work/slurm" run --executor slurm -q)"
grep -c '"_type":"ended"' "$work"/slurm/records/*.jsonl | awk -F: '{s += $2} END {if (s != '"$n"') {print "expected '"$n"' ended records, found " s; exit 1}}'
echo "== the peer: the same $n commands as bare sbatch jobs"
mkdir -p "$work/bare/out"
b_start=$(now)
ids=()
for k in $(seq 1 "$n"); do
  ids+=("$(sbatch --parsable --chdir="$work/bare" --output=/dev/null --job-name=bench-bare \
    --wrap "echo $k > out/$k.txt")")
done
list=$(IFS=,; echo "${ids[*]}")
while [ -n "$(squeue -h -t PD,R,CG,CF -j "$list" 2>/dev/null)" ]; do sleep 0.2; done
b_end=$(now)
b_wall=$(python3 -c 'import sys; print(f"{float(sys.argv[2]) - float(sys.argv[1]):.3f}")' "$b_start" "$b_end")
[ "$(ls "$work/bare/out" | wc -l)" -eq "$n" ] || { echo "bare jobs missing outputs"; exit 1; }
echo "== the same $n stages, local executor (-j $(nproc))"
project "$work/local"
read -r l_wall l_self l_children <<< "$(measure -C "$work/local" run -q)"
cmp -s "$work/slurm/dossier.lock" "$work/local/dossier.lock" \
  || { echo "the two runs' locks differ"; exit 1; }

python3 - "$n" "$s_wall" "$s_self" "$s_children" "$l_wall" "$l_self" "$l_children" "$b_wall" <<'EOF'
import sys
n = int(sys.argv[1])
s_wall, s_self, s_children, l_wall, l_self, l_children, b_wall = map(float, sys.argv[2:])
print(f"slurm: wall {s_wall:.2f} s ({s_wall / n * 1000:.0f} ms per job); controller CPU "
      f"{s_self:.2f} s own + {s_children:.2f} s in Slurm commands")
print(f"  controller CPU per job: {s_self / n * 1000:.1f} ms own, "
      f"{(s_self + s_children) / n * 1000:.1f} ms with the Slurm commands")
print(f"local: wall {l_wall:.2f} s; CPU {l_self:.2f} s own + {l_children:.2f} s in the commands")
print(f"bare sbatch jobs: wall {b_wall:.2f} s")
print(f"wall ratio slurm/local: {s_wall / l_wall:.1f}; dossier through slurm / bare sbatch jobs: "
      f"{s_wall / b_wall:.2f}")
print("the locks of both runs are byte-identical")
EOF
