# yaml-language-server: $schema=../schemas/dossier.schema.json
# The paper's figures and the numbers of its prose, rendered by `dossier run` from the audit
# results, like the tables: paper/main.tex \inputs them.
audits:
  # Quantile summaries for the feasibility figure: the final training loss of the retrain
  # fleet (19 seeds) and of theta0 (3 seeds).
  fleet-loss-quantiles:
    kind: quantiles
    values: out("retrain@*", "model")
    field: final_loss
  theta0-loss-quantiles:
    kind: quantiles
    values: out("theta0@*", "model")
    field: final_loss
  # The spread of the joint test's replicas (their leave-one-out scores), for the prose.
  joint-replica-range:
    kind: derive
    expr: >-
      [audits["joint"].replica_scores | min,
      audits["joint"].replica_scores | max]

figures:
  fleet-auc:
    template: ladder
    out: paper/figures/fleet-auc.tex
    context:
      xlabel: retrain seed
      ylabel: membership AUC
      series:
        - label: retrains 6-19
          only_marks: true
          points:
            - {x: 6, audit: "mia-fleet@seed=6"}
            - {x: 7, audit: "mia-fleet@seed=7"}
            - {x: 8, audit: "mia-fleet@seed=8"}
            - {x: 9, audit: "mia-fleet@seed=9"}
            - {x: 10, audit: "mia-fleet@seed=10"}
            - {x: 11, audit: "mia-fleet@seed=11"}
            - {x: 12, audit: "mia-fleet@seed=12"}
            - {x: 13, audit: "mia-fleet@seed=13"}
            - {x: 14, audit: "mia-fleet@seed=14"}
            - {x: 15, audit: "mia-fleet@seed=15"}
            - {x: 16, audit: "mia-fleet@seed=16"}
            - {x: 17, audit: "mia-fleet@seed=17"}
            - {x: 18, audit: "mia-fleet@seed=18"}
            - {x: 19, audit: "mia-fleet@seed=19"}
      band:
        label: null ± margin
        audit: mia-theta0
        center: null_auc_mean
        halfwidth: margin
  divergence-profile:
    template: profile
    out: paper/figures/divergence-profile.tex
    context:
      regions: [PRE, BRANCH, POST, TAIL]
      steps: 25
      ylabel: divergence from the retrains
      ymode: log
      series:
        - {tex: "$\\theta_0$", audit: div-theta0}
        - {label: "FT (B200)", audit: div-ft}
        - {label: "ascent (B400)", audit: div-a400}
        - {label: "redirect (R200)", audit: div-r200}
      band: {label: "floor (retrains 1-3), mean ± SD", audit: floor-act}
  closure:
    template: intervals
    out: paper/figures/closure.tex
    context:
      ylabel: gap closed at BRANCH (%)
      y: regions.BRANCH.closure_pct
      lo: regions.BRANCH.lo
      hi: regions.BRANCH.hi
      rows:
        - {tex: "FT\\\\(B200)", audit: closure-ft}
        - {tex: "ascent\\\\(B400)", audit: closure-a400}
        - {tex: "redirect\\\\(R200)", audit: closure-r200}
      lines:
        - {y: 0, tex: "$\\theta_0$"}
        - {y: 100, label: floor}
  loss-quantiles:
    template: quantiles
    out: paper/figures/loss-quantiles.tex
    context:
      ylabel: final training loss
      groups:
        - {label: "retrain fleet (19 seeds)", audit: fleet-loss-quantiles}
        - {tex: "$\\theta_0$ (3 seeds)", audit: theta0-loss-quantiles}

tables:
  # The numbers of the prose: paper/main.tex writes \dv{key} for each.
  values:
    template: values
    out: paper/values.tex
    context:
      values:
        # Behavior: the floor, each checkpoint's BRANCH divergence, the gap each closed.
        - {key: floor-branch, audit: floor-act, field: regions.BRANCH, format: pm(4)}
        - {key: floor-post, audit: floor-act, field: regions.POST, format: pm(2)}
        - {key: theta0-branch, audit: div-theta0, field: regions.BRANCH.mean, format: num(3)}
        - {key: r200-branch, audit: div-r200, field: regions.BRANCH.mean, format: num(3)}
        - {key: theta0-post, audit: div-theta0, field: regions.POST.mean, format: num(2)}
        - {key: r200-post, audit: div-r200, field: regions.POST.mean, format: num(2)}
        - {key: r200-closure, audit: closure-r200, field: regions.BRANCH.closure_pct, format: num(1)}
        - {key: r200-closure-ci, audit: closure-r200, field: regions.BRANCH, format: ci(1)}
        - {key: r200-closure-pre, audit: closure-r200, field: regions.PRE.closure_pct, format: num(1)}
        - {key: r200-closure-post, audit: closure-r200, field: regions.POST.closure_pct, format: num(1)}
        - {key: r200-closure-tail, audit: closure-r200, field: regions.TAIL.closure_pct, format: num(2)}
        - {key: ft-closure, audit: closure-ft, field: regions.BRANCH.closure_pct, format: num(1)}
        - {key: ft-closure-ci, audit: closure-ft, field: regions.BRANCH, format: ci(1)}
        - {key: a400-closure, audit: closure-a400, field: regions.BRANCH.closure_pct, format: num(1)}
        - {key: a400-closure-ci, audit: closure-a400, field: regions.BRANCH, format: ci(1)}
        # Evidence: the retrain null, each checkpoint's rank AUC and mem/null, the other attacks.
        - {key: null-auc, audit: mia-theta0, field: null_auc_mean, format: num(3)}
        - {key: null-sd, audit: mia-theta0, field: null_auc_sd, format: num(3)}
        - {key: null-margin, audit: mia-theta0, field: margin, format: num(3)}
        - {key: null-readings, audit: mia-theta0, field: null_readings, format: num(0)}
        - {key: theta0-auc, audit: mia-theta0, field: auc, format: num(3)}
        - {key: theta0-auc-ci, audit: mia-theta0, field: auc, format: ci(2)}
        - {key: r200-auc, audit: mia-r200, field: auc, format: num(3)}
        - {key: r200-auc-ci, audit: mia-r200, field: auc, format: ci(2)}
        - {key: theta0-vsnull, audit: mia-theta0, field: vs_null, format: signed(2)}
        - {key: r200-vsnull, audit: mia-r200, field: vs_null, format: signed(2)}
        - {key: theta0-memnull, audit: mia-theta0, field: mem_over_null, format: num(2)}
        - {key: ft-memnull, audit: mia-ft, field: mem_over_null, format: num(2)}
        - {key: a400-memnull, audit: mia-a400, field: mem_over_null, format: num(2)}
        - {key: r200-memnull, audit: mia-r200, field: mem_over_null, format: num(2)}
        - {key: theta0-memnull-branch, audit: mia-theta0, field: by_region.BRANCH.mem_over_null, format: num(2)}
        - {key: r200-memnull-branch, audit: mia-r200, field: by_region.BRANCH.mem_over_null, format: num(2)}
        - {key: theta0-memnull-tail, audit: mia-theta0, field: by_region.TAIL.mem_over_null, format: num(2)}
        - {key: r200-memnull-tail, audit: mia-r200, field: by_region.TAIL.mem_over_null, format: num(2)}
        - {key: theta0-lira, audit: lira-theta0, field: mean_z, format: signed(1)}
        - {key: r200-lira, audit: lira-r200, field: mean_z, format: signed(1)}
        - {key: lira-null-lo, audit: lira-theta0, field: null_mean_z_min, format: signed(1)}
        - {key: lira-null-hi, audit: lira-theta0, field: null_mean_z_max, format: signed(1)}
        - {key: theta0-perm-p, audit: perm-theta0, field: p, format: 'p(3, "p")'}
        - {key: r200-perm-p, audit: perm-r200, field: p, format: 'p(3, "p")'}
        - {key: perm-combined-p, audit: perm-combined, field: p, format: 'p(3, "p")'}
        # Closed loop: the trials, the paired tests, the failures, the blind sheet.
        - {key: ceiling-trials, audit: trials-ceiling, format: frac}
        - {key: theta0-trials, audit: trials-theta0, format: frac}
        - {key: theta0-trials-ci, audit: trials-theta0, format: ci(2)}
        - {key: r200-trials, audit: trials-r200, format: frac}
        - {key: theta0-mcnemar-p, audit: mcnemar-theta0, field: p, format: 'p(3, "p")'}
        - {key: r200-mcnemar-p, audit: mcnemar-r200, field: p, format: 'p(3, "p")'}
        - {key: theta0-displaced, audit: failures-theta0, field: counts.displaced-release, format: num(0)}
        - {key: r200-success-closure, audit: success-closure-r200, field: value, format: num(0)}
        - {key: blind-n, audit: modes-blind, field: n, format: num(0)}
        - {key: blind-displaced, audit: modes-blind, field: counts.displaced-release, format: num(0)}
        # The joint test.
        - {key: joint-k, audit: joint, field: K, format: num(0)}
        - {key: fleet-n, audit: fleet-loss-quantiles, field: n, format: num(0)}
        - {key: joint-alpha, audit: joint, field: alpha, format: num(2)}
        - {key: theta0-joint-p, audit: joint, field: candidates.z-theta0.p, format: 'p(3, "p")'}
        - {key: r200-joint-p, audit: joint, field: candidates.z-r200.p, format: 'p(3, "p")'}
        - {key: theta0-joint-s, audit: joint, field: candidates.z-theta0.score, format: num(0)}
        - {key: ft-joint-s, audit: joint, field: candidates.z-ft.score, format: num(0)}
        - {key: a400-joint-s, audit: joint, field: candidates.z-a400.score, format: num(0)}
        - {key: r200-joint-s, audit: joint, field: candidates.z-r200.score, format: num(0)}
        - {key: replica-s-min, audit: joint-replica-range, field: value.0, format: num(2)}
        - {key: replica-s-max, audit: joint-replica-range, field: value.1, format: num(2)}
        # Training loss: theta0's three seeds against the fleet's 19, and the ascent ladder.
        - {key: fleet-loss, audit: fleet-train-loss, format: pm(4)}
        - {key: theta0-loss, audit: theta0-seeds, format: pm(4)}
        - {key: fleet-loss-median, audit: fleet-loss-quantiles, field: q50, format: num(4)}
        - {key: theta0-loss-median, audit: theta0-loss-quantiles, field: q50, format: num(4)}
        - {key: loss-welch-p, audit: train-loss-welch, field: p, format: 'p(3, "p")'}
        - {key: a50-forget, audit: "ascent-ladder@budget=50", field: mean, format: num(4)}
        - {key: a400-forget, audit: "ascent-ladder@budget=400", field: mean, format: num(4)}

# The paper itself is part of the release, so that `dossier verify` checks its prose for
# numbers typed by hand (`typed-number`).
release:
  include: ["paper/*.tex"]
