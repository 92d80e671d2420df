#!/usr/bin/env bash
# How the example campaign's shipped history (dossier.ledger, dossier.lock, records/, results/,
# paper/tables/, data/trials.csv, secret/trial-map.json) was made, in order. It starts from
# nothing, so it refuses to run where a ledger exists: a ledger is never rewritten, and this
# script is the record of the decisions, not a way to redo them.
#
#   bash examples/toybc/history.sh      (from the repository root, dossier built with --release)
set -euo pipefail
cd "$(dirname "$0")/../.."
dossier=./target/release/dossier
if [ -e dossier.ledger ]; then
  echo "history.sh: dossier.ledger exists; this script only writes a history from nothing" >&2
  exit 2
fi

# 1. The preregistration and the amendment that redirect needs, frozen before anything runs.
$dossier freeze act-c50 --yes
$dossier freeze feasibility-gate --yes

# 2. The closed-loop rollouts, then the blind scoring sheet: the trials of every condition,
#    shuffled, with the trial -> condition map sealed before anyone scores the sheet.
$dossier run rollouts -q
target/release/toybc blind --trials runs/rollouts/{ceiling,theta0,r200}.csv \
  --conditions ceiling theta0 r200 --out data/trials.csv --map secret/trial-map.json
$dossier seal trial-map
$dossier record trials

# 3. Everything else: the fleet, the ladder, the measurements, every audit and table.
$dossier run --strict

# 4. The learning-rate sweep diverged: invalidated, kept, and shown only in its exhibit.
$dossier freeze lr-sweep --yes
$dossier run --strict

# 5. The blind work is done (every blind run finished, the sheet recorded): the map is opened,
#    and the nonce published, so anyone can check the map against the seal's commitment.
$dossier unseal trial-map
$dossier run --strict
$dossier ledger verify
$dossier ledger rules
