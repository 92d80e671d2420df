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

figures:
  fleet-auc:
    template: ladder
    out: paper/figures/fleet-auc.tex
    context:
      xlabel: retrain seed
      ylabel: membership AUC
      legend: north east
      series:
        - label: retrain of the ceiling fleet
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
        label: retrain null, mean ± margin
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
        - {label: "FT (B200)", audit: closure-ft}
        - {label: "ascent (B400)", audit: closure-a400}
        - {label: "redirect (R200)", audit: closure-r200}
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
        - {key: r200-closure, audit: closure-r200, field: regions.BRANCH.closure_pct, format: num(1)}
        - {key: r200-closure-ci, audit: closure-r200, field: regions.BRANCH, format: ci(1)}
        - {key: r200-auc, audit: mia-r200, field: auc, format: num(3)}
        - {key: r200-trials, audit: trials-r200, format: frac}
