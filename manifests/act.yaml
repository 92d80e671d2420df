# yaml-language-server: $schema=../schemas/dossier.schema.json
# The ladder: ceiling fleet, theta0, fine-tuning, gradient ascent and redirect, then
# per-frame losses and action banks for the audits.
runs:
  retrain:
    matrix: {seed: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]}
    cmd: >-
      target/release/toybc train --episodes {{ split("retain") }} --seed {{ seed }}
      --steps {{ params.steps }} --out {{ outs.model }}
    deps: [target/release/toybc]
    outs: {model: "runs/retrain/s{{ seed }}/model.json"}
    params: {steps: 2000}
    status: confirmatory
    prereg: act-c50
  theta0:
    matrix: {seed: [1, 2, 3]}
    cmd: >-
      target/release/toybc train --episodes {{ split("episodes") }} --seed {{ seed }}
      --steps {{ params.steps }} --out {{ outs.model }}
    deps: [target/release/toybc]
    outs: {model: "runs/theta0/s{{ seed }}/model.json"}
    params: {steps: 2000}
    status: confirmatory
    prereg: act-c50
  ft:
    cmd: >-
      target/release/toybc finetune --model {{ out("theta0@seed=1", "model") }}
      --episodes {{ split("retain") }} --budget 200 --out {{ outs.model }}
    outs: {model: runs/ft/model.json}
    status: confirmatory
    prereg: act-c50
  ascent:
    matrix: {budget: [50, 100, 200, 400]}
    cmd: >-
      target/release/toybc ascent --model {{ out("theta0@seed=1", "model") }}
      --episodes {{ split("forget") }} --budget {{ budget }} --out {{ outs.model }}
    outs: {model: "runs/ascent/b{{ budget }}/model.json"}
    status: confirmatory
    prereg: act-c50
  redirect:
    matrix: {budget: [200, 400]}
    cmd: >-
      target/release/toybc redirect --model {{ out("theta0@seed=1", "model") }}
      --episodes {{ split("forget") }} --budget {{ budget }} --out {{ outs.model }}
    outs: {model: "runs/redirect/b{{ budget }}/model.json"}
    status: confirmatory
    prereg: act-c50
  # An over-budget rung run after the results were in: exploratory, and marked as such.
  ascent-overbudget:
    cmd: >-
      target/release/toybc ascent --model {{ out("theta0@seed=1", "model") }}
      --episodes {{ split("forget") }} --budget 800 --out {{ outs.model }}
    outs: {model: runs/ascent/b800/model.json}
    status: exploratory
  # The invalidated sweep (see manifests/prereg.yaml).
  ft-sweep:
    matrix: {lr: ["1e-3", "3e-3", "1e-2"]}
    cmd: >-
      target/release/toybc finetune --model {{ out("theta0@seed=1", "model") }}
      --episodes {{ split("retain") }} --lr {{ lr }} --budget 200 --out {{ outs.model }}
    outs: {model: "runs/ft-sweep/lr{{ lr }}/model.json"}
    status: exploratory

  # Measurements: per-frame losses (membership), action banks (behavior) and closed-loop
  # rollouts (trials), each read from a model through `out()`.
  losses-retrain:
    matrix: {seed: [1, 2, 3, 4, 5]}
    cmd: >-
      target/release/toybc losses --model {{ out("retrain@seed=" ~ seed, "model") }}
      --episodes {{ split("forget-audit") }} --holdout {{ split("holdout") }} --out {{ outs.losses }}
    outs: {losses: "runs/losses/retrain-s{{ seed }}.csv"}
    status: confirmatory
    prereg: act-c50
  losses:
    matrix: {model: [theta0, ft, r200]}
    cmd: >-
      target/release/toybc losses --model {{ deps[0] }}
      --episodes {{ split("forget-audit") }} --holdout {{ split("holdout") }} --out {{ outs.losses }}
    deps: ["{{ params.models[model] }}"]
    params:
      models: {theta0: runs/theta0/s1/model.json, ft: runs/ft/model.json, r200: runs/redirect/b200/model.json}
    outs: {losses: "runs/losses/{{ model }}.csv"}
    status: confirmatory
    prereg: act-c50
  bank-retrain:
    matrix: {seed: [1, 2, 3]}
    cmd: >-
      target/release/toybc bank --model {{ out("retrain@seed=" ~ seed, "model") }} --samples 4
      --seed 11 --out {{ outs.bank }} --regions {{ outs.regions }}
    outs:
      bank: "runs/banks/retrain-s{{ seed }}.npy"
      regions: "runs/banks/retrain-s{{ seed }}.regions.json"
    status: confirmatory
    prereg: act-c50
  bank:
    matrix: {model: [theta0, r200]}
    cmd: >-
      target/release/toybc bank --model {{ deps[0] }} --samples 4 --seed 11
      --out {{ outs.bank }} --regions {{ outs.regions }}
    deps: ["{{ params.models[model] }}"]
    params:
      models: {theta0: runs/theta0/s1/model.json, r200: runs/redirect/b200/model.json}
    outs:
      bank: "runs/banks/{{ model }}.npy"
      regions: "runs/banks/{{ model }}.regions.json"
    status: confirmatory
    prereg: act-c50
  rollouts:
    matrix: {model: [ceiling, theta0, r200]}
    cmd: >-
      target/release/toybc rollout --model {{ deps[0] }} --trials 20 --seed 5 --out {{ outs.trials }}
    deps: ["{{ params.models[model] }}"]
    params:
      models: {ceiling: runs/retrain/s1/model.json, theta0: runs/theta0/s1/model.json, r200: runs/redirect/b200/model.json}
    outs: {trials: "runs/rollouts/{{ model }}.csv"}
    status: confirmatory
    prereg: act-c50
    blind_to: trial-map
