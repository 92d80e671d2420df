# yaml-language-server: $schema=../schemas/dossier.schema.json
# The ladder: ceiling fleet, theta0, fine-tuning, gradient ascent and redirect, then
# per-frame losses, action banks and closed-loop rollouts for the audits. Every command is the
# example program `examples/toybc` (a cargo workspace of its own), built by the first run so
# that the binary is a produced, hashed input of everything downstream. Its sources, manifest
# and lock are frozen with the preregistration (`files:` of act-c50, the same list), so the
# build is confirmatory; they are all the build reads (`--locked` keeps it to the committed
# lock), so a reviewer can rebuild it from the release (`verify --reexecute`). `--target-dir target`
# puts the binary at its declared path whatever cargo's configuration says (CARGO_TARGET_DIR,
# CARGO_BUILD_TARGET_DIR, `build.target-dir`).
#
# Every confirmatory command carries `freeze_seed("act-c50")`, a number drawn from the
# preregistration's freeze entry: the program mixes it into every seeded draw (training,
# banks, rollouts), so no result could have been computed before the freeze, and `dossier
# verify` reports each of these runs as provably after it. The build carries it in the
# environment only (a binary does not depend on it).
runs:
  build:
    cmd: >-
      TOYBC_FREEZE_SEED={{ freeze_seed("act-c50") }}
      cargo build --release --locked --quiet --manifest-path examples/toybc/Cargo.toml
      --target-dir target
    deps:
      - examples/toybc/Cargo.toml
      - examples/toybc/Cargo.lock
      - examples/toybc/src/main.rs
      - examples/toybc/src/measure.rs
      - examples/toybc/src/model.rs
      - examples/toybc/src/operators.rs
      - examples/toybc/src/rng.rs
      - examples/toybc/src/task.rs
      - examples/toybc/src/train.rs
    outs: {bin: target/release/toybc}
    status: confirmatory
    prereg: act-c50
  retrain:
    matrix: {seed: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]}
    cmd: >-
      target/release/toybc --freeze-seed {{ freeze_seed("act-c50") }} train --episodes {{ split("retain") }} --seed {{ seed }}
      --steps {{ params.steps }} --out {{ outs.model }}
    deps: [target/release/toybc]
    outs: {model: "runs/retrain/s{{ seed }}/model.json"}
    params: {steps: 2000}
    status: confirmatory
    prereg: act-c50
  theta0:
    matrix: {seed: [1, 2, 3]}
    cmd: >-
      target/release/toybc --freeze-seed {{ freeze_seed("act-c50") }} train --episodes {{ split("episodes") }} --seed {{ seed }}
      --steps {{ params.steps }} --out {{ outs.model }}
    deps: [target/release/toybc]
    outs: {model: "runs/theta0/s{{ seed }}/model.json"}
    params: {steps: 2000}
    status: confirmatory
    prereg: act-c50
  ft:
    cmd: >-
      target/release/toybc --freeze-seed {{ freeze_seed("act-c50") }} finetune --model {{ out("theta0@seed=1", "model") }}
      --episodes {{ split("retain") }} --budget 200 --out {{ outs.model }}
    outs: {model: runs/ft/model.json}
    status: confirmatory
    prereg: act-c50
  ascent:
    matrix: {budget: [50, 100, 200, 400]}
    cmd: >-
      target/release/toybc --freeze-seed {{ freeze_seed("act-c50") }} ascent --model {{ out("theta0@seed=1", "model") }}
      --episodes {{ split("forget") }} --budget {{ budget }} --out {{ outs.model }}
    outs: {model: "runs/ascent/b{{ budget }}/model.json"}
    status: confirmatory
    prereg: act-c50
  redirect:
    matrix: {budget: [200, 400]}
    cmd: >-
      target/release/toybc --freeze-seed {{ freeze_seed("act-c50") }} redirect --model {{ out("theta0@seed=1", "model") }}
      --episodes {{ split("forget") }} --budget {{ budget }} --out {{ outs.model }}
    outs: {model: "runs/redirect/b{{ budget }}/model.json"}
    status: confirmatory
    prereg: act-c50
  # An over-budget rung run after the results were in: exploratory, and marked as such.
  ascent-overbudget:
    cmd: >-
      target/release/toybc --freeze-seed {{ freeze_seed("act-c50") }} ascent --model {{ out("theta0@seed=1", "model") }}
      --episodes {{ split("forget") }} --budget 800 --out {{ outs.model }}
    outs: {model: runs/ascent/b800/model.json}
    status: exploratory
  # The invalidated sweep (see manifests/prereg.yaml).
  ft-sweep:
    matrix: {lr: ["0.5", "1.5", "2.5"]}
    cmd: >-
      target/release/toybc --freeze-seed {{ freeze_seed("act-c50") }} finetune --model {{ out("theta0@seed=1", "model") }}
      --episodes {{ split("retain") }} --lr {{ lr }} --budget 200 --out {{ outs.model }}
    outs: {model: "runs/ft-sweep/lr{{ lr }}/model.json"}
    status: exploratory

  # Measurements: per-frame losses (membership), action banks (behavior) and closed-loop
  # rollouts (trials), each read from a model through `out()`.
  losses-retrain:
    matrix: {seed: [1, 2, 3, 4, 5]}
    cmd: >-
      target/release/toybc --freeze-seed {{ freeze_seed("act-c50") }} losses --model {{ out("retrain@seed=" ~ seed, "model") }}
      --episodes {{ split("forget-audit") }} --holdout {{ split("holdout") }} --out {{ outs.losses }}
    outs: {losses: "runs/losses/retrain-s{{ seed }}.csv"}
    status: confirmatory
    prereg: act-c50
  losses:
    matrix: {model: [theta0, ft, r200, a400]}
    cmd: >-
      target/release/toybc --freeze-seed {{ freeze_seed("act-c50") }} losses --model {{ deps[0] }}
      --episodes {{ split("forget-audit") }} --holdout {{ split("holdout") }} --out {{ outs.losses }}
    deps: ["{{ params.models[model] }}"]
    params:
      models:
        theta0: runs/theta0/s1/model.json
        ft: runs/ft/model.json
        r200: runs/redirect/b200/model.json
        a400: runs/ascent/b400/model.json
    outs: {losses: "runs/losses/{{ model }}.csv"}
    status: confirmatory
    prereg: act-c50
  # The rest of the ceiling fleet, measured as replicas for the joint conformal test: floor
  # (seeds 1-3) within the evidence null (1-5) within the fleet (1-19). Losses of 1-5 and banks
  # of 1-3 are the null's and the floor's own; the fleet measures the others.
  losses-fleet:
    matrix: {seed: [6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]}
    cmd: >-
      target/release/toybc --freeze-seed {{ freeze_seed("act-c50") }} losses --model {{ out("retrain@seed=" ~ seed, "model") }}
      --episodes {{ split("forget-audit") }} --holdout {{ split("holdout") }} --out {{ outs.losses }}
    outs: {losses: "runs/losses/fleet-s{{ seed }}.csv"}
    status: confirmatory
    prereg: act-c50
  bank-fleet:
    matrix: {seed: [4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]}
    cmd: >-
      target/release/toybc --freeze-seed {{ freeze_seed("act-c50") }} bank --model {{ out("retrain@seed=" ~ seed, "model") }} --samples 4
      --seed 11 --out {{ outs.bank }} --regions {{ outs.regions }}
    outs:
      bank: "runs/banks/fleet-s{{ seed }}.npy"
      regions: "runs/banks/fleet-s{{ seed }}.regions.json"
    status: confirmatory
    prereg: act-c50
  bank-retrain:
    matrix: {seed: [1, 2, 3]}
    cmd: >-
      target/release/toybc --freeze-seed {{ freeze_seed("act-c50") }} bank --model {{ out("retrain@seed=" ~ seed, "model") }} --samples 4
      --seed 11 --out {{ outs.bank }} --regions {{ outs.regions }}
    outs:
      bank: "runs/banks/retrain-s{{ seed }}.npy"
      regions: "runs/banks/retrain-s{{ seed }}.regions.json"
    status: confirmatory
    prereg: act-c50
  bank:
    matrix: {model: [theta0, ft, r200, a400]}
    cmd: >-
      target/release/toybc --freeze-seed {{ freeze_seed("act-c50") }} bank --model {{ deps[0] }} --samples 4 --seed 11
      --out {{ outs.bank }} --regions {{ outs.regions }}
    deps: ["{{ params.models[model] }}"]
    params:
      models:
        theta0: runs/theta0/s1/model.json
        ft: runs/ft/model.json
        r200: runs/redirect/b200/model.json
        a400: runs/ascent/b400/model.json
    outs:
      bank: "runs/banks/{{ model }}.npy"
      regions: "runs/banks/{{ model }}.regions.json"
    status: confirmatory
    prereg: act-c50
  rollouts:
    matrix: {model: [ceiling, theta0, r200]}
    cmd: >-
      target/release/toybc --freeze-seed {{ freeze_seed("act-c50") }} rollout --model {{ deps[0] }} --trials 20 --seed 5 --out {{ outs.trials }}
      --failures {{ outs.failures }}
    deps: ["{{ params.models[model] }}"]
    params:
      models: {ceiling: runs/retrain/s1/model.json, theta0: runs/theta0/s1/model.json, r200: runs/redirect/b200/model.json}
    outs:
      trials: "runs/rollouts/{{ model }}.csv"
      failures: "runs/rollouts/{{ model }}.failures.csv"
    status: confirmatory
    prereg: act-c50
    blind_to: trial-map
