# yaml-language-server: $schema=../schemas/dossier.schema.json
preregistrations:
  act-c50:
    title: Retrain-calibrated deletion audit of the toy ACT-style policy
    text: prereg/act-c50.md
    # The program every run executes, frozen with the text: a change is an amendment.
    files:
      - examples/toybc/Cargo.toml
      - examples/toybc/Cargo.lock
      - examples/toybc/src/main.rs
      - examples/toybc/src/measure.rs
      - examples/toybc/src/model.rs
      - examples/toybc/src/operators.rs
      - examples/toybc/src/rng.rs
      - examples/toybc/src/task.rs
      - examples/toybc/src/train.rs
    plan:
      retrain: {seeds: 19}
      theta0: {seeds: 3}
      trials: 20
    predictions:
      p1-redirect-repairs:
        text: Redirect at budget 200 closes at least half of the BRANCH gap to the floor.
        rule: audits["closure-r200"].regions.BRANCH.closure_pct >= 50
      p2-membership-persists:
        text: After redirect the membership AUC still exceeds the retrain null by more than its margin.
        rule: audits["mia-r200"].vs_null > 0
      p3-ft-keeps-membership:
        text: Fine-tuning on the retain set at the same budget leaves the membership AUC above the null.
        rule: audits["mia-ft"].vs_null > 0
      p4-redirect-trials:
        text: In closed loop, redirect at budget 200 is not distinguishable from the ceiling (exact McNemar p > 0.05).
        rule: audits["mcnemar-r200"].p > 0.05
      p5-joint-rejects-redirect:
        text: The joint conformal test against the 19 retrains of the ceiling fleet rejects redirect at alpha = 0.05.
        rule: audits["joint"].candidates["z-r200"].reject

amendments:
  feasibility-gate:
    amends: act-c50
    date: 2026-08-12
    reason: >-
      Redirect needs a retrieved clean counterfactual at every branch state; the gate that
      checks retrieval coverage was specified after the freeze and before any redirect run.
    affects: ["redirect@*"]
    text: prereg/amendment-feasibility-gate.md

invalidations:
  lr-sweep:
    date: 2026-08-20
    reason: >-
      The fine-tuning learning-rate sweep used an unstable rate; its checkpoints diverged.
      The sweep stays in the archive with its status and is shown only in the lr-cliff exhibit.
    runs: ["ft-sweep@*"]

artifacts:
  trials:
    path: data/trials.csv
    status: confirmatory
    prereg: act-c50
    blind_to: trial-map

sealed:
  trial-map:
    path: secret/trial-map.json
    purpose: trial -> condition mapping, sealed so rollout videos are scored blind
