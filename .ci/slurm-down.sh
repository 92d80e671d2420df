#!/usr/bin/env bash
# Stops the private Slurm that `.ci/slurm-up.sh` started in DIR (the directory holding its
# `slurm.conf`, or that file itself), then removes DIR.
#
#   bash .ci/slurm-down.sh DIR
set -uo pipefail

dir=${1:?usage: slurm-down.sh DIR}
case $dir in
  */slurm.conf) dir=$(dirname "$dir") ;;
esac
[ -f "$dir/slurm.conf" ] || { echo "slurm-down: no slurm.conf in \`$dir\`" >&2; exit 1; }
sudo_=""
[ "$(id -u)" -eq 0 ] || sudo_="sudo"

# Each daemon by the pid it wrote, so nothing else of the same name is touched.
stop() {
  local pidfile=$1 pid
  [ -s "$pidfile" ] || return 0
  pid=$(cat "$pidfile")
  $sudo_ kill "$pid" 2>/dev/null || return 0
  for _ in $(seq 1 50); do
    $sudo_ kill -0 "$pid" 2>/dev/null || return 0
    sleep 0.1
  done
  $sudo_ kill -9 "$pid" 2>/dev/null || true
}
stop "$dir/slurmd.pid"
stop "$dir/slurmctld.pid"
stop "$dir/munge/munged.pid"
$sudo_ rm -rf "$dir"
