# yaml-language-server: $schema=../schemas/dossier.schema.json
# The paper's tables for this campaign, rendered by `dossier run` from the audit results.
tables:
  evidence-ladder:
    template: templates/evidence-ladder.tex.j2   # the built-in `evidence-ladder`, as a project file
    out: paper/tables/evidence-ladder.tex
    context:
      rows:
        - {tex: "$\\theta_0$", audit: mia-theta0}
        - {label: "FT (B200)", audit: mia-ft}
        - {label: "ascent (B400)", audit: mia-a400}
        - {label: "redirect (R200)", audit: mia-r200}
  two-axis:
    template: two-axis
    out: paper/tables/two-axis.tex
    context:
      blocks:
        - label: toy ACT-style policy (RFF ridge, chunk 25)
          note: behavior on the 25-step chunk at BRANCH, with its 95% bootstrap interval; evidence against retrains 1-5
          behavior_ci: true
          rows:
            - {label: "FT (B200)", behavior: closure-ft, evidence: mia-ft}
            - {label: "ascent (B400)", behavior: closure-a400, evidence: mia-a400}
            - {label: "redirect (R200)", behavior: closure-r200, evidence: mia-r200}
  floor:
    template: floor
    out: paper/tables/floor.tex
    context:
      regions: [PRE, BRANCH, POST, TAIL]
      digits: 4
      floor_row: {label: "floor (retrains 1-3)"}
      conventions:
        - {label: "25-step chunk", floor: floor-act}
      rows:
        - {tex: "$\\theta_0$", audits: [div-theta0]}
        - {label: "FT (B200)", audits: [div-ft]}
        - {label: "ascent (B400)", audits: [div-a400]}
        - {label: "redirect (R200)", audits: [div-r200]}
  trials-table:
    template: trials
    out: paper/tables/trials.tex
    context:
      arms:
        - label: toy sim
          rows:
            - {label: "ceiling", wilson: trials-ceiling, failures: failures-ceiling}
            - {tex: "$\\theta_0$", wilson: trials-theta0, mcnemar: mcnemar-theta0, failures: failures-theta0}
            - {label: "redirect (R200)", wilson: trials-r200, mcnemar: mcnemar-r200, failures: failures-r200}
  conformal:
    template: conformal
    out: paper/tables/conformal.tex
    context:
      audit: joint
      coordinates:
        - {label: "BRANCH div.", field: value.0, digits: 4}
        - {tex: "$|\\log \\texttt{mem/null}|$", field: value.1}
        - {tex: "$|\\mathrm{AUC} - \\mathrm{null}|$", field: value.2}
      rows:
        - {tex: "$\\theta_0$", candidate: z-theta0, coordinates: [z-theta0, z-theta0, z-theta0]}
        - {label: "FT (B200)", candidate: z-ft, coordinates: [z-ft, z-ft, z-ft]}
        - {label: "ascent (B400)", candidate: z-a400, coordinates: [z-a400, z-a400, z-a400]}
        - {label: "redirect (R200)", candidate: z-r200, coordinates: [z-r200, z-r200, z-r200]}
  predictions:
    template: predictions
    out: paper/tables/predictions.tex
    context: {prereg: act-c50}
  # The invalidated sweep stays in the archive and is shown here only, marked.
  lr-cliff-table:
    template: paper/templates/exhibit.tex.j2
    out: paper/tables/lr-cliff.tex
    allow: [invalidated]
    context:
      header: ["FT learning rate ($\\times 1/L$)", "final retain loss"]
      rows:
        - {label: "0.5", audit: "lr-cliff@lr=0.5"}
        - {label: "1.5", audit: "lr-cliff@lr=1.5"}
        - {label: "2.5", audit: "lr-cliff@lr=2.5"}
  ascent-ladder-table:
    template: paper/templates/exhibit.tex.j2
    out: paper/tables/ascent-ladder.tex
    context:
      header: ["ascent budget", "final forget loss"]
      rows:
        - {label: "B50", audit: "ascent-ladder@budget=50"}
        - {label: "B100", audit: "ascent-ladder@budget=100"}
        - {label: "B200", audit: "ascent-ladder@budget=200"}
        - {label: "B400", audit: "ascent-ladder@budget=400"}
