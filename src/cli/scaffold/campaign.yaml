# yaml-language-server: $schema=../schemas/dossier.schema.json
# A small campaign: three splits, a preregistration, a fleet of seeded runs, an audit and a
# table. `dossier validate` checks it; `dossier graph` shows its DAG; after
# `dossier freeze main`, `dossier run` runs it all and renders paper/tables/evidence.tex.

splits:
  episodes:
    range: [0, 100]        # half-open: episodes 0..99
    size: 100
  forget:
    sample: {from: episodes, n: 20, seed: 7}
  retain:
    minus: [episodes, forget]
    disjoint_from: [forget]

preregistrations:
  main:
    title: Does the edit remove what the forget set taught?
    text: prereg/main.md   # the verbatim document; frozen with `dossier freeze main`
    plan: {train: {seeds: 3}}
    predictions:
      gap:
        text: The edited model's membership AUC lies within the retrain null.
        rule: audits["mia"].vs_null <= 0

runs:
  train:
    matrix: {seed: [1, 2, 3]}
    # Commands are minijinja templates: matrix variables, `params`, `outs`, `deps`,
    # `split(name)` (a file listing that split's ids) and `out(selector, name)`.
    cmd: >-
      mkdir -p runs/train/s{{ seed }} &&
      echo "seed={{ seed }} lr={{ params.lr }} episodes=$(wc -l < {{ split("retain") }})"
      > {{ outs.model }}
    outs: {model: "runs/train/s{{ seed }}/model.txt"}
    params: {lr: 0.01}
    status: confirmatory
    prereg: main
  losses:
    matrix: {seed: [1, 2, 3]}
    # A stand-in for an evaluation program: per-episode losses of the model in a format the
    # audits read, {"scores": {"<episode>": loss}} (plain sh; replace it with your own).
    cmd: >-
      test -s {{ out("train@seed=" ~ seed, "model") }} &&
      { printf '{"scores": {'; sep='';
      while read -r e; do
      printf '%s"%s": 1.%02d' "$sep" "$e" $(( (e * 37 + {{ seed }} * 11) % 100 )); sep=', ';
      done < {{ split("episodes") }}; printf '}}\n'; } > {{ outs.losses }}
    outs: {losses: "runs/train/s{{ seed }}/losses.json"}
    status: confirmatory
    prereg: main

audits:
  mia:
    kind: mia
    model: out("losses@seed=1", "losses")
    null_models: out("losses@seed={2,3}", "losses")
    members: forget
    nonmembers: retain
    bootstrap: {resamples: 2000, seed: 7}

# Tables are rendered by `dossier run` from audit results only; `dossier templates` lists the
# built-in templates and `dossier templates show evidence-ladder` says what `context` it reads.
tables:
  evidence:
    template: evidence-ladder
    out: paper/tables/evidence.tex
    context:
      rows:
        - {label: "seed 1", audit: mia}
