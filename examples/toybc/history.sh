#!/usr/bin/env bash
# How the example campaign's shipped history (dossier.ledger, dossier.lock, records/, results/,
# paper/tables/, data/trials.csv, secret/trial-map.json, examples/toybc/demo-tsa-ca.pem) was
# made, in order. It starts from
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

# 6. When: a time-stamp over the head, after every result. A release would ask a public
#    authority (`--tsa https://freetsa.org/tsr`); here a throwaway local one
#    (examples/toybc/demo_tsa.py), whose CA certificate ships as examples/toybc/demo-tsa-ca.pem.
coproc TSA { python3 examples/toybc/demo_tsa.py examples/toybc/demo-tsa-ca.pem; }
read -r tsa_url <&"${TSA[0]}"
$dossier ledger timestamp --tsa "$tsa_url"
kill "$TSA_PID"
$dossier ledger verify --tsa-ca examples/toybc/demo-tsa-ca.pem
$dossier ledger rules
