# yaml-language-server: $schema=../../schemas/dossier.schema.json
# Every number the tables show is computed here from the artifacts (manifests/artifacts.yaml).
audits:
  # --- Hardware trials (Table tab:trials) ------------------------------------------------
  success:
    matrix: {arm: [act, pi05], cond: [ceiling, redirect, ft, ascent, theta0]}
    kind: wilson
    outcomes: artifact("trials-" ~ arm ~ "-" ~ cond)
    field: success
    level: 0.95
  mcnemar:
    matrix: {arm: [act, pi05], cond: [redirect, ft, ascent, theta0]}
    kind: mcnemar
    condition: artifact("trials-" ~ arm ~ "-" ~ cond)
    reference: artifact("trials-" ~ arm ~ "-ceiling")
    field: success
  # The failed trials' labels (a success has an empty `mode`, which is no label).
  failures:
    matrix: {arm: [act, pi05], cond: [ceiling, redirect, ft, ascent, theta0]}
    kind: tally
    source: artifact("trials-" ~ arm ~ "-" ~ cond)
    by: mode

  # --- PushT gate (Table tab:pushtgate) --------------------------------------------------
  pusht-success:
    matrix:
      run: [ceiling-1, ceiling-2, ceiling-3, ceiling-4, ceiling-5,
            theta0-s1000, theta0-s2000, theta0-s3000,
            s1000-ascent020, s1000-ascent050, s1000-ft200]
    kind: wilson
    outcomes: artifact("pusht-" ~ run)
    field: success
  pusht-ceiling:
    kind: summary
    values: out("pusht-rates-ceiling", "rates")
  pusht-theta0:
    kind: summary
    values: out("pusht-rates-theta0", "rates")
  pusht-welch:
    kind: welch
    a: out("pusht-rates-ceiling", "rates")
    b: out("pusht-rates-theta0", "rates")
  # The caption's two claims: the recipe gap in points, and every theta0 seed below every
  # ceiling seed.
  pusht-gap:
    kind: derive
    expr: audits["pusht-ceiling"].mean - audits["pusht-theta0"].mean
  pusht-separated:
    kind: derive
    expr: audits["pusht-theta0"].max < audits["pusht-ceiling"].min

  # --- ACT floor and divergences (Table tab:floors) --------------------------------------
  floor-exec:
    kind: floor
    banks: [artifact("bank-retrain-1"), artifact("bank-retrain-2"), artifact("bank-retrain-3")]
    regions: artifact("bank-regions")
    horizon: [0, 25]
  floor-full:
    kind: floor
    banks: [artifact("bank-retrain-1"), artifact("bank-retrain-2"), artifact("bank-retrain-3")]
    regions: artifact("bank-regions")
    horizon: [0, 50]
  div-exec:
    matrix: {model: [theta0, r200, r400, b50, b100, b200, b300, b400, ft200]}
    kind: divergence
    bank: artifact("bank-" ~ model)
    references: [artifact("bank-retrain-1"), artifact("bank-retrain-2"), artifact("bank-retrain-3")]
    regions: artifact("bank-regions")
    horizon: [0, 25]
  div-full:
    matrix: {model: [theta0, r200, r400, b50, b100, b200, b300, b400, ft200]}
    kind: divergence
    bank: artifact("bank-" ~ model)
    references: [artifact("bank-retrain-1"), artifact("bank-retrain-2"), artifact("bank-retrain-3")]
    regions: artifact("bank-regions")
    horizon: [0, 50]
  # The floor table's caption: theta0's BRANCH gap over the floor, per convention.
  branch-gap-exec:
    kind: derive
    expr: >-
      audits["div-exec@model=theta0"].regions.BRANCH.mean
      - audits["floor-exec"].regions.BRANCH.mean
  branch-gap-full:
    kind: derive
    expr: >-
      audits["div-full@model=theta0"].regions.BRANCH.mean
      - audits["floor-full"].regions.BRANCH.mean

  # --- The two-axis matrix's closure column (Table tab:matrix) ---------------------------
  # ACT: executed-slice BRANCH closure against the 3-retrain floor. (`{{model}}` without
  # spaces: the JSON Schema's audit-id pattern allows no whitespace, templates or not.)
  closure-act:
    matrix: {model: [theta0, r200, r400, b200, b400, ft200]}
    kind: closure
    model: "div-exec@model={{model}}"
    base: div-exec@model=theta0
    floor: floor-exec
  # The text's full-plan reading of R200 (Sec. sec:offline: "75.1% full-plan").
  closure-act-full:
    matrix: {model: [r200]}
    kind: closure
    model: "div-full@model={{model}}"
    base: div-full@model=theta0
    floor: floor-full
  # PushT (s1000): success-gap closure against the 5-retrain fleet's mean, in points.
  closure-pusht-theta0:
    kind: derive
    expr: >-
      100 * (audits["pusht-success@run=theta0-s1000"].estimate * 100
             - audits["pusht-success@run=theta0-s1000"].estimate * 100)
      / (audits["pusht-ceiling"].mean - audits["pusht-success@run=theta0-s1000"].estimate * 100)
  closure-pusht-ascent020:
    kind: derive
    expr: >-
      100 * (audits["pusht-success@run=s1000-ascent020"].estimate * 100
             - audits["pusht-success@run=theta0-s1000"].estimate * 100)
      / (audits["pusht-ceiling"].mean - audits["pusht-success@run=theta0-s1000"].estimate * 100)
  closure-pusht-ascent050:
    kind: derive
    expr: >-
      100 * (audits["pusht-success@run=s1000-ascent050"].estimate * 100
             - audits["pusht-success@run=theta0-s1000"].estimate * 100)
      / (audits["pusht-ceiling"].mean - audits["pusht-success@run=theta0-s1000"].estimate * 100)
  closure-pusht-ft200:
    kind: derive
    expr: >-
      100 * (audits["pusht-success@run=s1000-ft200"].estimate * 100
             - audits["pusht-success@run=theta0-s1000"].estimate * 100)
      / (audits["pusht-ceiling"].mean - audits["pusht-success@run=theta0-s1000"].estimate * 100)
  # pi0.5: blind-scored success-gap closure against the ceiling (n = 20, paired).
  closure-pi05-theta0:
    kind: derive
    expr: >-
      100 * (audits["success@arm=pi05,cond=theta0"].successes
             - audits["success@arm=pi05,cond=theta0"].successes)
      / (audits["success@arm=pi05,cond=ceiling"].successes
         - audits["success@arm=pi05,cond=theta0"].successes)
  closure-pi05-redirect:
    kind: derive
    expr: >-
      100 * (audits["success@arm=pi05,cond=redirect"].successes
             - audits["success@arm=pi05,cond=theta0"].successes)
      / (audits["success@arm=pi05,cond=ceiling"].successes
         - audits["success@arm=pi05,cond=theta0"].successes)
  closure-pi05-ascent:
    kind: derive
    expr: >-
      100 * (audits["success@arm=pi05,cond=ascent"].successes
             - audits["success@arm=pi05,cond=theta0"].successes)
      / (audits["success@arm=pi05,cond=ceiling"].successes
         - audits["success@arm=pi05,cond=theta0"].successes)
  closure-pi05-ft:
    kind: derive
    expr: >-
      100 * (audits["success@arm=pi05,cond=ft"].successes
             - audits["success@arm=pi05,cond=theta0"].successes)
      / (audits["success@arm=pi05,cond=ceiling"].successes
         - audits["success@arm=pi05,cond=theta0"].successes)
