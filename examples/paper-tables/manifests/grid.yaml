# yaml-language-server: $schema=../../schemas/dossier.schema.json
# The grid tables: tab:fourteen, tab:fairness, tab:pushtseeds, tab:lrcliff, tab:regions and
# tab:pi05robot, from the second transcription (tools/transcribe_grid.py), with the built-in
# template `grid` (`dossier templates show grid`).
preregistrations:
  transcription-grid:
    title: The paper's comparison, per-seed, region and robot tables, from transcribed inputs
    text: prereg/transcription-grid.md
    files: [tools/transcribe_grid.py]

artifacts:
  # Printed summaries, one JSON file a table row.
  fourteen-redirect: {path: data/printed/fourteen/redirect.json, status: confirmatory, prereg: transcription-grid}
  fourteen-finetune: {path: data/printed/fourteen/finetune.json, status: confirmatory, prereg: transcription-grid}
  fourteen-euk: {path: data/printed/fourteen/euk.json, status: confirmatory, prereg: transcription-grid}
  fourteen-blindspot: {path: data/printed/fourteen/blindspot.json, status: confirmatory, prereg: transcription-grid}
  fourteen-rmu: {path: data/printed/fourteen/rmu.json, status: confirmatory, prereg: transcription-grid}
  fourteen-neggradplus: {path: data/printed/fourteen/neggradplus.json, status: confirmatory, prereg: transcription-grid}
  fourteen-fisher: {path: data/printed/fourteen/fisher.json, status: confirmatory, prereg: transcription-grid}
  fourteen-simnpo: {path: data/printed/fourteen/simnpo.json, status: confirmatory, prereg: transcription-grid}
  fourteen-npo: {path: data/printed/fourteen/npo.json, status: confirmatory, prereg: transcription-grid}
  fourteen-ssd: {path: data/printed/fourteen/ssd.json, status: confirmatory, prereg: transcription-grid}
  fourteen-taskvector: {path: data/printed/fourteen/taskvector.json, status: confirmatory, prereg: transcription-grid}
  fourteen-earlier: {path: data/printed/fourteen/earlier.json, status: confirmatory, prereg: transcription-grid}
  fairness-npo-tether10: {path: data/printed/fairness/npo-tether10.json, status: confirmatory, prereg: transcription-grid}
  fairness-npo-tether3: {path: data/printed/fairness/npo-tether3.json, status: confirmatory, prereg: transcription-grid}
  fairness-simnpo: {path: data/printed/fairness/simnpo.json, status: confirmatory, prereg: transcription-grid}
  fairness-neggrad-tether10: {path: data/printed/fairness/neggrad-tether10.json, status: confirmatory, prereg: transcription-grid}
  fairness-ssd: {path: data/printed/fairness/ssd.json, status: confirmatory, prereg: transcription-grid}
  fairness-ga-tether10: {path: data/printed/fairness/ga-tether10.json, status: confirmatory, prereg: transcription-grid}
  fairness-blindspot: {path: data/printed/fairness/blindspot.json, status: confirmatory, prereg: transcription-grid}
  pushtseeds-s1000-ascent020: {path: data/printed/pushtseeds/s1000-ascent020.json, status: confirmatory, prereg: transcription-grid}
  # Over budget and guard-stopped: exploratory, as the s1000 rollouts of tools/transcribe.py.
  pushtseeds-s1000-ascent050: {path: data/printed/pushtseeds/s1000-ascent050.json, status: exploratory}
  pushtseeds-s1000-ft200: {path: data/printed/pushtseeds/s1000-ft200.json, status: confirmatory, prereg: transcription-grid}
  pushtseeds-s2000-ascent020: {path: data/printed/pushtseeds/s2000-ascent020.json, status: confirmatory, prereg: transcription-grid}
  pushtseeds-s2000-ascent050: {path: data/printed/pushtseeds/s2000-ascent050.json, status: exploratory}
  pushtseeds-s2000-ft200: {path: data/printed/pushtseeds/s2000-ft200.json, status: confirmatory, prereg: transcription-grid}
  pushtseeds-s3000-ascent020: {path: data/printed/pushtseeds/s3000-ascent020.json, status: confirmatory, prereg: transcription-grid}
  pushtseeds-s3000-ascent050: {path: data/printed/pushtseeds/s3000-ascent050.json, status: exploratory}
  pushtseeds-s3000-ft200: {path: data/printed/pushtseeds/s3000-ft200.json, status: confirmatory, prereg: transcription-grid}
  lrcliff-ft-lr1e-6: {path: data/printed/lrcliff/ft-lr1e-6.json, status: confirmatory, prereg: transcription-grid}
  lrcliff-ft-lr2.5e-6: {path: data/printed/lrcliff/ft-lr2.5e-6.json, status: confirmatory, prereg: transcription-grid}
  lrcliff-ft-lr1e-5: {path: data/printed/lrcliff/ft-lr1e-5.json, status: confirmatory, prereg: transcription-grid}
  lrcliff-void-r020: {path: data/printed/lrcliff/void-r020.json, status: confirmatory, prereg: transcription-grid}
  lrcliff-void-r032: {path: data/printed/lrcliff/void-r032.json, status: confirmatory, prereg: transcription-grid}
  lrcliff-void-r050: {path: data/printed/lrcliff/void-r050.json, status: confirmatory, prereg: transcription-grid}
  regions-pre: {path: data/printed/regions/pre.json, status: confirmatory, prereg: transcription-grid}
  regions-branch: {path: data/printed/regions/branch.json, status: confirmatory, prereg: transcription-grid}
  regions-post: {path: data/printed/regions/post.json, status: confirmatory, prereg: transcription-grid}
  regions-tail: {path: data/printed/regions/tail.json, status: confirmatory, prereg: transcription-grid}
  # The s2000 and s3000 edits' PushT rollouts (rollout,success), 250 each.
  pusht-s2000-ascent020: {path: data/pusht/s2000-ascent020.csv, status: confirmatory, prereg: transcription-grid}
  pusht-s2000-ascent050: {path: data/pusht/s2000-ascent050.csv, status: exploratory}
  pusht-s2000-ft200: {path: data/pusht/s2000-ft200.csv, status: confirmatory, prereg: transcription-grid}
  pusht-s3000-ascent020: {path: data/pusht/s3000-ascent020.csv, status: confirmatory, prereg: transcription-grid}
  pusht-s3000-ascent050: {path: data/pusht/s3000-ascent050.csv, status: exploratory}
  pusht-s3000-ft200: {path: data/pusht/s3000-ft200.csv, status: confirmatory, prereg: transcription-grid}
  # pi0.5 per-trial channels (trial,release,grasp,carry), 20 trials a condition.
  pi05-channels-ceiling: {path: data/pi05/ceiling.csv, status: confirmatory, prereg: transcription-grid}
  pi05-channels-redirect: {path: data/pi05/redirect.csv, status: confirmatory, prereg: transcription-grid}
  pi05-channels-ft: {path: data/pi05/ft.csv, status: confirmatory, prereg: transcription-grid}
  pi05-channels-ascent: {path: data/pi05/ascent.csv, status: confirmatory, prereg: transcription-grid}
  pi05-channels-theta0: {path: data/pi05/theta0.csv, status: confirmatory, prereg: transcription-grid}

audits:
  # --- tab:fourteen ---
  fourteen-recovery:
    matrix: {method: [redirect, finetune, euk, blindspot, rmu, neggradplus, fisher, simnpo, npo, ssd, taskvector, earlier]}
    kind: summary
    values: artifact("fourteen-" ~ method)
    field: recovery
  fourteen-auc:
    matrix: {method: [redirect, finetune, euk, blindspot, rmu, neggradplus, fisher, simnpo, npo, ssd, taskvector, earlier]}
    kind: summary
    values: artifact("fourteen-" ~ method)
    field: auc_dist
  fourteen-ft-seeds:
    kind: summary
    values: artifact("fourteen-finetune")
    field: seed_recovery
  # --- tab:fairness ---
  fairness-sr:
    matrix: {method: [npo-tether10, npo-tether3, simnpo, neggrad-tether10, ssd, ga-tether10, blindspot]}
    kind: summary
    values: artifact("fairness-" ~ method)
    field: mean_sr
  fairness-recovery:
    matrix: {method: [npo-tether10, npo-tether3, simnpo, neggrad-tether10, ssd, ga-tether10, blindspot]}
    kind: summary
    values: artifact("fairness-" ~ method)
    field: recovery
  fairness-auc:
    matrix: {method: [npo-tether10, npo-tether3, simnpo, neggrad-tether10, ssd, ga-tether10, blindspot]}
    kind: summary
    values: artifact("fairness-" ~ method)
    field: auc_dist
  # --- tab:pushtseeds: success per rollout set for the s2000 and s3000 edits (the s1000
  # ones and the theta0 seeds are `pusht-success` of audits.yaml), and each edit's delta.
  pusht-success-seeds:
    matrix: {run: [s2000-ascent020, s2000-ascent050, s2000-ft200, s3000-ascent020, s3000-ascent050, s3000-ft200]}
    kind: wilson
    outcomes: artifact("pusht-" ~ run)
    field: success
  pusht-delta-s1000-ascent020:
    kind: derive
    expr: 100 * (audits["pusht-success@run=s1000-ascent020"].estimate - audits["pusht-success@run=theta0-s1000"].estimate)
  pusht-delta-s1000-ascent050:
    kind: derive
    expr: 100 * (audits["pusht-success@run=s1000-ascent050"].estimate - audits["pusht-success@run=theta0-s1000"].estimate)
  pusht-delta-s1000-ft200:
    kind: derive
    expr: 100 * (audits["pusht-success@run=s1000-ft200"].estimate - audits["pusht-success@run=theta0-s1000"].estimate)
  pusht-delta-s2000-ascent020:
    kind: derive
    expr: 100 * (audits["pusht-success-seeds@run=s2000-ascent020"].estimate - audits["pusht-success@run=theta0-s2000"].estimate)
  pusht-delta-s2000-ascent050:
    kind: derive
    expr: 100 * (audits["pusht-success-seeds@run=s2000-ascent050"].estimate - audits["pusht-success@run=theta0-s2000"].estimate)
  pusht-delta-s2000-ft200:
    kind: derive
    expr: 100 * (audits["pusht-success-seeds@run=s2000-ft200"].estimate - audits["pusht-success@run=theta0-s2000"].estimate)
  pusht-delta-s3000-ascent020:
    kind: derive
    expr: 100 * (audits["pusht-success-seeds@run=s3000-ascent020"].estimate - audits["pusht-success@run=theta0-s3000"].estimate)
  pusht-delta-s3000-ascent050:
    kind: derive
    expr: 100 * (audits["pusht-success-seeds@run=s3000-ascent050"].estimate - audits["pusht-success@run=theta0-s3000"].estimate)
  pusht-delta-s3000-ft200:
    kind: derive
    expr: 100 * (audits["pusht-success-seeds@run=s3000-ft200"].estimate - audits["pusht-success@run=theta0-s3000"].estimate)
  seeds-retain:
    matrix: {run: [s1000-ascent020, s1000-ascent050, s1000-ft200, s2000-ascent020, s2000-ascent050, s2000-ft200, s3000-ascent020, s3000-ascent050, s3000-ft200]}
    kind: summary
    values: artifact("pushtseeds-" ~ run)
    field: retain
  seeds-forget:
    matrix: {run: [s1000-ascent020, s1000-ascent050, s1000-ft200, s2000-ascent020, s2000-ascent050, s2000-ft200, s3000-ascent020, s3000-ascent050, s3000-ft200]}
    kind: summary
    values: artifact("pushtseeds-" ~ run)
    field: forget
  seeds-steps:
    matrix: {run: [s1000-ascent020, s1000-ascent050, s1000-ft200, s2000-ascent020, s2000-ascent050, s2000-ft200, s3000-ascent020, s3000-ascent050, s3000-ft200]}
    kind: summary
    values: artifact("pushtseeds-" ~ run)
    field: steps
  seeds-budget:
    matrix: {run: [s1000-ascent020, s1000-ascent050, s1000-ft200, s2000-ascent020, s2000-ascent050, s2000-ft200, s3000-ascent020, s3000-ascent050, s3000-ft200]}
    kind: summary
    values: artifact("pushtseeds-" ~ run)
    field: budget
  # --- tab:lrcliff ---
  lrcliff-steps:
    matrix: {row: [ft-lr1e-6, ft-lr2.5e-6, ft-lr1e-5, void-r020, void-r032, void-r050]}
    kind: summary
    values: artifact("lrcliff-" ~ row)
    field: steps
  lrcliff-budget:
    matrix: {row: [ft-lr1e-6, ft-lr2.5e-6, ft-lr1e-5, void-r020, void-r032, void-r050]}
    kind: summary
    values: artifact("lrcliff-" ~ row)
    field: budget
  lrcliff-retain:
    matrix: {row: [ft-lr1e-6, ft-lr2.5e-6, ft-lr1e-5, void-r020, void-r032, void-r050]}
    kind: summary
    values: artifact("lrcliff-" ~ row)
    field: retain
  lrcliff-forget:
    matrix: {row: [ft-lr1e-6, ft-lr2.5e-6, ft-lr1e-5, void-r020, void-r032, void-r050]}
    kind: summary
    values: artifact("lrcliff-" ~ row)
    field: forget
  lrcliff-collateral:
    matrix: {row: [ft-lr1e-6, ft-lr2.5e-6, ft-lr1e-5, void-r020, void-r032, void-r050]}
    kind: summary
    values: artifact("lrcliff-" ~ row)
    field: collateral
  # --- tab:regions ---
  regions-share:
    matrix: {region: [pre, branch, post, tail]}
    kind: summary
    values: artifact("regions-" ~ region)
    field: share
  regions-theta0:
    matrix: {region: [pre, branch, post, tail]}
    kind: summary
    values: artifact("regions-" ~ region)
    field: theta0
  regions-ft200:
    matrix: {region: [pre, branch, post, tail]}
    kind: summary
    values: artifact("regions-" ~ region)
    field: ft200
  regions-r200:
    matrix: {region: [pre, branch, post, tail]}
    kind: summary
    values: artifact("regions-" ~ region)
    field: r200
  regions-b300:
    matrix: {region: [pre, branch, post, tail]}
    kind: summary
    values: artifact("regions-" ~ region)
    field: b300
  # --- tab:pi05robot ---
  pi05-release:
    matrix: {cond: [ceiling, redirect, ft, ascent, theta0]}
    kind: summary
    values: artifact("pi05-channels-" ~ cond)
    field: release
  pi05-grasp:
    matrix: {cond: [ceiling, redirect, ft, ascent, theta0]}
    kind: summary
    values: artifact("pi05-channels-" ~ cond)
    field: grasp
  pi05-carry:
    matrix: {cond: [ceiling, redirect, ft, ascent, theta0]}
    kind: summary
    values: artifact("pi05-channels-" ~ cond)
    field: carry
