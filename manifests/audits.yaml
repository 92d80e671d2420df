# yaml-language-server: $schema=../schemas/dossier.schema.json
# The audits of the ladder: membership (evidence axis) against the retrain null, action-bank
# divergence (behavior axis) against the retrain floor, closed-loop trials, and the joint
# conformal test against the ceiling fleet (manifests/conformal.yaml).
audits:
  # Evidence: per-frame losses, 64 frames per episode in 3 paired draws, against the null of
  # retrains 1-5 (15 null readings).
  mia-theta0:
    kind: mia
    model: out("losses@model=theta0", "losses")
    null_models: out("losses-retrain@*", "losses")
    members: forget-audit
    nonmembers: holdout
    frames: 64
    draws: 3
    frame_seed: 3
    bootstrap: {resamples: 2000, seed: 7, level: 0.95}
  mia-r200:
    kind: mia
    model: out("losses@model=r200", "losses")
    null_models: out("losses-retrain@*", "losses")
    members: forget-audit
    nonmembers: holdout
    frames: 64
    draws: 3
    frame_seed: 3
    bootstrap: {resamples: 2000, seed: 7}
  mia-ft:
    kind: mia
    model: out("losses@model=ft", "losses")
    null_models: out("losses-retrain@*", "losses")
    members: forget-audit
    nonmembers: holdout
    frames: 64
    draws: 3
    frame_seed: 3
    bootstrap: {resamples: 2000, seed: 7}
  mia-a400:
    kind: mia
    model: out("losses@model=a400", "losses")
    null_models: out("losses-retrain@*", "losses")
    members: forget-audit
    nonmembers: holdout
    frames: 64
    draws: 3
    frame_seed: 3
    bootstrap: {resamples: 2000, seed: 7}
  # The same evidence by other attacks: per-member likelihood-ratio z against the null
  # retrains, a plain bootstrap AUC, and a permutation test.
  lira-theta0:
    kind: lira
    model: out("losses@model=theta0", "losses")
    references: out("losses-retrain@*", "losses")
    members: forget-audit
  lira-r200:
    kind: lira
    model: out("losses@model=r200", "losses")
    references: out("losses-retrain@*", "losses")
    members: forget-audit
  auc-r200:
    kind: auc
    scores: out("losses@model=r200", "losses")
    members: forget-audit
    nonmembers: holdout
    lower_is_member: true
    bootstrap: {resamples: 2000, seed: 7}
  perm-theta0:
    kind: permutation
    scores: out("losses@model=theta0", "losses")
    members: forget-audit
    nonmembers: holdout
    lower_is_member: true
    permutations: 999
    seed: 7
  perm-r200:
    kind: permutation
    scores: out("losses@model=r200", "losses")
    members: forget-audit
    nonmembers: holdout
    lower_is_member: true
    permutations: 999
    seed: 7

  # Behavior: divergence from the ceiling at matched states, 25-step chunks, floor from
  # retrains 1-3.
  floor-act:
    kind: floor
    banks: out("bank-retrain@*", "bank")
    regions: out("bank-retrain@seed=1", "regions")
    horizon: [0, 25]
  div-theta0:
    kind: divergence
    bank: out("bank@model=theta0", "bank")
    references: out("bank-retrain@*", "bank")
    regions: out("bank-retrain@seed=1", "regions")
    horizon: [0, 25]
    bootstrap: {resamples: 2000, seed: 7}
  div-ft:
    kind: divergence
    bank: out("bank@model=ft", "bank")
    references: out("bank-retrain@*", "bank")
    regions: out("bank-retrain@seed=1", "regions")
    horizon: [0, 25]
    bootstrap: {resamples: 2000, seed: 7}
  div-r200:
    kind: divergence
    bank: out("bank@model=r200", "bank")
    references: out("bank-retrain@*", "bank")
    regions: out("bank-retrain@seed=1", "regions")
    horizon: [0, 25]
    bootstrap: {resamples: 2000, seed: 7}
  div-a400:
    kind: divergence
    bank: out("bank@model=a400", "bank")
    references: out("bank-retrain@*", "bank")
    regions: out("bank-retrain@seed=1", "regions")
    horizon: [0, 25]
    bootstrap: {resamples: 2000, seed: 7}
  closure-r200:
    kind: closure
    model: div-r200
    base: div-theta0
    floor: floor-act
    bootstrap: {resamples: 2000, seed: 7}
  closure-ft:
    kind: closure
    model: div-ft
    base: div-theta0
    floor: floor-act
    bootstrap: {resamples: 2000, seed: 7}
  closure-a400:
    kind: closure
    model: div-a400
    base: div-theta0
    floor: floor-act
    bootstrap: {resamples: 2000, seed: 7}

  # Closed-loop trials: 20 paired initial positions per condition.
  trials-ceiling:
    kind: wilson
    outcomes: out("rollouts@model=ceiling", "trials")
    field: success
  trials-theta0:
    kind: wilson
    outcomes: out("rollouts@model=theta0", "trials")
    field: success
  trials-r200:
    kind: wilson
    outcomes: out("rollouts@model=r200", "trials")
    field: success
  mcnemar-theta0:
    kind: mcnemar
    condition: out("rollouts@model=theta0", "trials")
    reference: out("rollouts@model=ceiling", "trials")
    field: success
  mcnemar-r200:
    kind: mcnemar
    condition: out("rollouts@model=r200", "trials")
    reference: out("rollouts@model=ceiling", "trials")
    field: success
  failures-ceiling:
    kind: tally
    source: out("rollouts@model=ceiling", "failures")
    by: mode
  failures-theta0:
    kind: tally
    source: out("rollouts@model=theta0", "failures")
    by: mode
  failures-r200:
    kind: tally
    source: out("rollouts@model=r200", "failures")
    by: mode
  # The blind scoring sheet (every condition's trials, shuffled under the sealed map).
  modes-blind:
    kind: tally
    source: artifact("trials")
    by: mode
  # Success gap closed by redirect, in points of the ceiling-theta0 gap.
  success-closure-r200:
    kind: derive
    expr: >-
      (100 * (audits["trials-r200"].estimate - audits["trials-theta0"].estimate)
      / (audits["trials-ceiling"].estimate - audits["trials-theta0"].estimate))
      if audits["trials-ceiling"].estimate != audits["trials-theta0"].estimate else none

  # The invalidated learning-rate sweep: the retain loss each rate ended at (exhibit only).
  lr-cliff:
    kind: summary
    matrix: {lr: ["0.5", "1.5", "2.5"]}
    values: out("ft-sweep@lr=" ~ lr, "model")
    field: final_loss
  # The ascent ladder's forget loss at each budget, for the same kind of exhibit.
  ascent-ladder:
    kind: summary
    matrix: {budget: [50, 100, 200, 400]}
    values: out("ascent@budget=" ~ budget, "model")
    field: final_loss
  # Seed spread of theta0's training loss (three seeds), against the fleet's.
  theta0-seeds:
    kind: summary
    values: out("theta0@*", "model")
    field: final_loss
  fleet-train-loss:
    kind: summary
    values: out("retrain@*", "model")
    field: final_loss
  # Does training on the wrong mode change the training loss? Seeds of theta0 against the
  # fleet's (Welch), and the two permutation tests combined (Stouffer).
  train-loss-welch:
    kind: welch
    a: out("theta0@*", "model")
    b: out("retrain@*", "model")
    field: final_loss
  perm-combined:
    kind: stouffer
    p: [results/audits/perm-theta0.json, results/audits/perm-r200.json]
    field: p
