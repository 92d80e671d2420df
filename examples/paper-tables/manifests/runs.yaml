# yaml-language-server: $schema=../../schemas/dossier.schema.json
# The PushT gate reads seed-level success rates. The raw inputs are per-rollout outcomes, so a
# run reduces each seed's rollouts to its rate in percent (one number per line, seed order);
# the summaries and the Welch test read these, the per-seed cells read Wilson audits of the
# same rollouts. Nothing here is typed: awk counts.
runs:
  pusht-rates-ceiling:
    cmd: >-
      for f in {{ deps }}; do
      awk -F, 'NR > 1 { n += 1; s += $2 } END { printf "%.6g\n", 100 * s / n }' "$f";
      done > {{ outs.rates }}
    deps:
      - data/pusht/ceiling-1.csv
      - data/pusht/ceiling-2.csv
      - data/pusht/ceiling-3.csv
      - data/pusht/ceiling-4.csv
      - data/pusht/ceiling-5.csv
    outs: {rates: runs/pusht/ceiling-rates.txt}
    status: confirmatory
    prereg: transcription
  pusht-rates-theta0:
    cmd: >-
      for f in {{ deps }}; do
      awk -F, 'NR > 1 { n += 1; s += $2 } END { printf "%.6g\n", 100 * s / n }' "$f";
      done > {{ outs.rates }}
    deps:
      - data/pusht/theta0-s1000.csv
      - data/pusht/theta0-s2000.csv
      - data/pusht/theta0-s3000.csv
    outs: {rates: runs/pusht/theta0-rates.txt}
    status: confirmatory
    prereg: transcription
