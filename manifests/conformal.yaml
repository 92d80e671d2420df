# yaml-language-server: $schema=../schemas/dossier.schema.json
# The joint conformal test (the paper's appendix on the joint audit): each checkpoint's audit
# vector z = [BRANCH divergence, |log mem/null|, |AUC - null|] against the same vector of the
# ceiling fleet's replicas, retrains 6-19, which are in neither the floor (1-3) nor the null
# (1-5). A derive audit's expression names literal audit ids, so the replicas are written out
# one by one (regenerate with `python3 examples/toybc/conformal.py > manifests/conformal.yaml`).
audits:
  mia-fleet:
    kind: mia
    matrix: {seed: [6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]}
    model: out("losses-fleet@seed=" ~ seed, "losses")
    null_models: out("losses-retrain@*", "losses")
    members: forget-audit
    nonmembers: holdout
    frames: 64
    draws: 3
    frame_seed: 3
  div-fleet:
    kind: divergence
    matrix: {seed: [6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]}
    bank: out("bank-fleet@seed=" ~ seed, "bank")
    references: out("bank-retrain@*", "bank")
    regions: out("bank-retrain@seed=1", "regions")
    horizon: [0, 25]
  z-fleet-s6:
    kind: derive
    expr: >-
      [audits["div-fleet@seed=6"].regions.BRANCH.mean,
      abs(log(audits["mia-fleet@seed=6"].mem_over_null)),
      abs(audits["mia-fleet@seed=6"].auc - audits["mia-fleet@seed=6"].null_auc_mean)]
  z-fleet-s7:
    kind: derive
    expr: >-
      [audits["div-fleet@seed=7"].regions.BRANCH.mean,
      abs(log(audits["mia-fleet@seed=7"].mem_over_null)),
      abs(audits["mia-fleet@seed=7"].auc - audits["mia-fleet@seed=7"].null_auc_mean)]
  z-fleet-s8:
    kind: derive
    expr: >-
      [audits["div-fleet@seed=8"].regions.BRANCH.mean,
      abs(log(audits["mia-fleet@seed=8"].mem_over_null)),
      abs(audits["mia-fleet@seed=8"].auc - audits["mia-fleet@seed=8"].null_auc_mean)]
  z-fleet-s9:
    kind: derive
    expr: >-
      [audits["div-fleet@seed=9"].regions.BRANCH.mean,
      abs(log(audits["mia-fleet@seed=9"].mem_over_null)),
      abs(audits["mia-fleet@seed=9"].auc - audits["mia-fleet@seed=9"].null_auc_mean)]
  z-fleet-s10:
    kind: derive
    expr: >-
      [audits["div-fleet@seed=10"].regions.BRANCH.mean,
      abs(log(audits["mia-fleet@seed=10"].mem_over_null)),
      abs(audits["mia-fleet@seed=10"].auc - audits["mia-fleet@seed=10"].null_auc_mean)]
  z-fleet-s11:
    kind: derive
    expr: >-
      [audits["div-fleet@seed=11"].regions.BRANCH.mean,
      abs(log(audits["mia-fleet@seed=11"].mem_over_null)),
      abs(audits["mia-fleet@seed=11"].auc - audits["mia-fleet@seed=11"].null_auc_mean)]
  z-fleet-s12:
    kind: derive
    expr: >-
      [audits["div-fleet@seed=12"].regions.BRANCH.mean,
      abs(log(audits["mia-fleet@seed=12"].mem_over_null)),
      abs(audits["mia-fleet@seed=12"].auc - audits["mia-fleet@seed=12"].null_auc_mean)]
  z-fleet-s13:
    kind: derive
    expr: >-
      [audits["div-fleet@seed=13"].regions.BRANCH.mean,
      abs(log(audits["mia-fleet@seed=13"].mem_over_null)),
      abs(audits["mia-fleet@seed=13"].auc - audits["mia-fleet@seed=13"].null_auc_mean)]
  z-fleet-s14:
    kind: derive
    expr: >-
      [audits["div-fleet@seed=14"].regions.BRANCH.mean,
      abs(log(audits["mia-fleet@seed=14"].mem_over_null)),
      abs(audits["mia-fleet@seed=14"].auc - audits["mia-fleet@seed=14"].null_auc_mean)]
  z-fleet-s15:
    kind: derive
    expr: >-
      [audits["div-fleet@seed=15"].regions.BRANCH.mean,
      abs(log(audits["mia-fleet@seed=15"].mem_over_null)),
      abs(audits["mia-fleet@seed=15"].auc - audits["mia-fleet@seed=15"].null_auc_mean)]
  z-fleet-s16:
    kind: derive
    expr: >-
      [audits["div-fleet@seed=16"].regions.BRANCH.mean,
      abs(log(audits["mia-fleet@seed=16"].mem_over_null)),
      abs(audits["mia-fleet@seed=16"].auc - audits["mia-fleet@seed=16"].null_auc_mean)]
  z-fleet-s17:
    kind: derive
    expr: >-
      [audits["div-fleet@seed=17"].regions.BRANCH.mean,
      abs(log(audits["mia-fleet@seed=17"].mem_over_null)),
      abs(audits["mia-fleet@seed=17"].auc - audits["mia-fleet@seed=17"].null_auc_mean)]
  z-fleet-s18:
    kind: derive
    expr: >-
      [audits["div-fleet@seed=18"].regions.BRANCH.mean,
      abs(log(audits["mia-fleet@seed=18"].mem_over_null)),
      abs(audits["mia-fleet@seed=18"].auc - audits["mia-fleet@seed=18"].null_auc_mean)]
  z-fleet-s19:
    kind: derive
    expr: >-
      [audits["div-fleet@seed=19"].regions.BRANCH.mean,
      abs(log(audits["mia-fleet@seed=19"].mem_over_null)),
      abs(audits["mia-fleet@seed=19"].auc - audits["mia-fleet@seed=19"].null_auc_mean)]
  z-theta0:
    kind: derive
    expr: >-
      [audits["div-theta0"].regions.BRANCH.mean,
      abs(log(audits["mia-theta0"].mem_over_null)),
      abs(audits["mia-theta0"].auc - audits["mia-theta0"].null_auc_mean)]
  z-ft:
    kind: derive
    expr: >-
      [audits["div-ft"].regions.BRANCH.mean,
      abs(log(audits["mia-ft"].mem_over_null)),
      abs(audits["mia-ft"].auc - audits["mia-ft"].null_auc_mean)]
  z-a400:
    kind: derive
    expr: >-
      [audits["div-a400"].regions.BRANCH.mean,
      abs(log(audits["mia-a400"].mem_over_null)),
      abs(audits["mia-a400"].auc - audits["mia-a400"].null_auc_mean)]
  z-r200:
    kind: derive
    expr: >-
      [audits["div-r200"].regions.BRANCH.mean,
      abs(log(audits["mia-r200"].mem_over_null)),
      abs(audits["mia-r200"].auc - audits["mia-r200"].null_auc_mean)]
  joint:
    kind: conformal
    replicas: [z-fleet-s6, z-fleet-s7, z-fleet-s8, z-fleet-s9, z-fleet-s10, z-fleet-s11, z-fleet-s12, z-fleet-s13, z-fleet-s14, z-fleet-s15, z-fleet-s16, z-fleet-s17, z-fleet-s18, z-fleet-s19]
    candidates: [z-theta0, z-ft, z-a400, z-r200]
    coordinates: ["this.value[0]", "this.value[1]", "this.value[2]"]
    alpha: 0.1
