"""Writes manifests/conformal.yaml: the joint conformal test's replica and candidate audits.

A derive audit's expression names literal audit ids, so each replica's audit vector is its own
declaration; this script writes them out. Usage: python3 examples/toybc/conformal.py > manifests/conformal.yaml
"""

SEEDS = range(6, 20)
CANDIDATES = ["theta0", "ft", "a400", "r200"]
SEED_LIST = ", ".join(map(str, SEEDS))

HEAD = f"""# yaml-language-server: $schema=../schemas/dossier.schema.json
# The joint conformal test (the paper's appendix on the joint audit): each checkpoint's audit
# vector z = [BRANCH divergence, |log mem/null|, |AUC - null|] against the same vector of the
# ceiling fleet's replicas, retrains 6-19, which are in neither the floor (1-3) nor the null
# (1-5). A derive audit's expression names literal audit ids, so the replicas are written out
# one by one (regenerate with `python3 examples/toybc/conformal.py > manifests/conformal.yaml`).
audits:
  mia-fleet:
    kind: mia
    matrix: {{seed: [{SEED_LIST}]}}
    model: out("losses-fleet@seed=" ~ seed, "losses")
    null_models: out("losses-retrain@*", "losses")
    members: forget-audit
    nonmembers: holdout
    frames: 64
    draws: 3
    frame_seed: 3
  div-fleet:
    kind: divergence
    matrix: {{seed: [{SEED_LIST}]}}
    bank: out("bank-fleet@seed=" ~ seed, "bank")
    references: out("bank-retrain@*", "bank")
    regions: out("bank-retrain@seed=1", "regions")
    horizon: [0, 25]"""


def z(name, div, mia):
    return f"""  {name}:
    kind: derive
    expr: >-
      [audits["{div}"].regions.BRANCH.mean,
      abs(log(audits["{mia}"].mem_over_null)),
      abs(audits["{mia}"].auc - audits["{mia}"].null_auc_mean)]"""


def main():
    parts = [HEAD]
    parts += [z(f"z-fleet-s{s}", f"div-fleet@seed={s}", f"mia-fleet@seed={s}") for s in SEEDS]
    parts += [z(f"z-{c}", f"div-{c}", f"mia-{c}") for c in CANDIDATES]
    replicas = ", ".join(f"z-fleet-s{s}" for s in SEEDS)
    candidates = ", ".join(f"z-{c}" for c in CANDIDATES)
    parts.append(f"""  joint:
    kind: conformal
    replicas: [{replicas}]
    candidates: [{candidates}]
    coordinates: ["this.value[0]", "this.value[1]", "this.value[2]"]
    alpha: 0.1""")
    print("\n".join(parts))


if __name__ == "__main__":
    main()
