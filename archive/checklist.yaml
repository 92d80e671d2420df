# The reproducibility statement of the example campaign, as checkable items.
# `dossier verify ARCHIVE` will report each item as satisfied or not; `require:` lists globs
# that must match at least one archived file and kinds that must be present; `every:` names
# families of which every one must be archived (each missing one is named).
items:
  - id: splits
    text: The released artifacts contain the dataset episode identities and every split.
    require: [splits, ".dossier/splits/*.txt"]
    every: [splits]
  - id: tables-from-artifacts
    text: >-
      The tables are regenerated from measured JSON artifacts; no number in any table is
      typed by hand.
    require: [tables, audits, "paper/tables/*.tex", "paper/tables/*.tex.json"]
    every: [tables]
  - id: confirmatory-runs
    text: Every confirmatory run is released with its execution records and its outputs.
    every: [confirmatory-runs]
  - id: audit-scores
    text: Per-demonstration audit scores are released.
    require: ["runs/losses/*.csv"]
  - id: prereg-texts
    text: The pre-registration and amendment texts are released.
    require: [preregistrations, amendments, "prereg/*.md"]
    every: [preregistrations, frozen]
  - id: blind-scoring
    text: >-
      The sealed trial-to-condition mapping is opened only after scoring, and released once
      opened.
    require: [seals, "secret/trial-map.json"]
  - id: trial-logs
    text: Per-trial outcome logs are released.
    require: [records, "data/trials.csv"]
    every: [artifacts]
  - id: invalidated-runs
    text: Invalidated runs are released alongside valid ones with their status recorded.
    require: [invalidated-runs]
