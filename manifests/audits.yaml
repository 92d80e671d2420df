# yaml-language-server: $schema=../schemas/dossier.schema.json
audits:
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
  div-r200:
    kind: divergence
    bank: out("bank@model=r200", "bank")
    references: out("bank-retrain@*", "bank")
    regions: out("bank-retrain@seed=1", "regions")
    horizon: [0, 25]
    bootstrap: {resamples: 2000, seed: 7}
  closure-r200:
    kind: closure
    model: div-r200
    base: div-theta0
    floor: floor-act
  trials-r200:
    kind: wilson
    outcomes: out("rollouts@model=r200", "trials")
  mcnemar-r200:
    kind: mcnemar
    condition: out("rollouts@model=r200", "trials")
    reference: out("rollouts@model=ceiling", "trials")
