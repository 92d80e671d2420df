# yaml-language-server: $schema=../../schemas/dossier.schema.json
# The paper's tables, rendered from the audits with dossier's built-in templates
# (`dossier templates show NAME` prints each with the context it expects).
tables:
  # Table tab:trials (hardware appendix).
  trials:
    template: trials
    out: tables/trials.tex
    context:
      arms:
        - label: ACT
          rows:
            - {label: ceiling, wilson: "success@arm=act,cond=ceiling", failures: "failures@arm=act,cond=ceiling"}
            - {label: redirect, wilson: "success@arm=act,cond=redirect", mcnemar: "mcnemar@arm=act,cond=redirect", failures: "failures@arm=act,cond=redirect"}
            - {label: FT, wilson: "success@arm=act,cond=ft", mcnemar: "mcnemar@arm=act,cond=ft", failures: "failures@arm=act,cond=ft"}
            - {label: ascent, wilson: "success@arm=act,cond=ascent", mcnemar: "mcnemar@arm=act,cond=ascent", failures: "failures@arm=act,cond=ascent"}
            - {tex: "$\\theta_0$", wilson: "success@arm=act,cond=theta0", mcnemar: "mcnemar@arm=act,cond=theta0", failures: "failures@arm=act,cond=theta0"}
        - tex: "$\\pi_{0.5}$"
          rows:
            - {label: ceiling, wilson: "success@arm=pi05,cond=ceiling", failures: "failures@arm=pi05,cond=ceiling"}
            - {label: redirect, wilson: "success@arm=pi05,cond=redirect", mcnemar: "mcnemar@arm=pi05,cond=redirect", failures: "failures@arm=pi05,cond=redirect"}
            - {label: FT, wilson: "success@arm=pi05,cond=ft", mcnemar: "mcnemar@arm=pi05,cond=ft", failures: "failures@arm=pi05,cond=ft"}
            - {label: ascent, wilson: "success@arm=pi05,cond=ascent", mcnemar: "mcnemar@arm=pi05,cond=ascent", failures: "failures@arm=pi05,cond=ascent"}
            - {tex: "$\\theta_0$", wilson: "success@arm=pi05,cond=theta0", mcnemar: "mcnemar@arm=pi05,cond=theta0", failures: "failures@arm=pi05,cond=theta0"}

  # Table tab:pushtgate (simulation appendix), with the caption's seed-level Welch test.
  pusht-gate:
    template: pusht-gate
    out: tables/pusht-gate.tex
    context:
      rows:
        - label: ceiling (5 retrains)
          seeds: [pusht-success@run=ceiling-1, pusht-success@run=ceiling-2, pusht-success@run=ceiling-3,
                  pusht-success@run=ceiling-4, pusht-success@run=ceiling-5]
          summary: pusht-ceiling
        - tex: "$\\theta_0$ (3 seeds)"
          seeds: [pusht-success@run=theta0-s1000, pusht-success@run=theta0-s2000, pusht-success@run=theta0-s3000]
          summary: pusht-theta0
      welch: pusht-welch

  # Table tab:floors (floor appendix): both horizon conventions.
  floor:
    template: floor
    out: tables/floor.tex
    context:
      regions: [BRANCH, POST, PRE, TAIL]
      conventions:
        - {label: "executed slice (25 steps, primary)", floor: floor-exec}
        - {label: "full plan (50 steps, diagnostic)", floor: floor-full}
      floor_row: {label: floor (3 pairs)}
      rows:
        - {tex: "$\\theta_0$", audits: [div-exec@model=theta0, div-full@model=theta0]}
        - {label: R200, audits: [div-exec@model=r200, div-full@model=r200]}
        - {label: R400, audits: [div-exec@model=r400, div-full@model=r400]}
        - {label: B50, audits: [div-exec@model=b50, div-full@model=b50]}
        - {label: B100, audits: [div-exec@model=b100, div-full@model=b100]}
        - {label: B200, audits: [div-exec@model=b200, div-full@model=b200]}
        - {label: B300, audits: [div-exec@model=b300, div-full@model=b300]}
        - {label: B400, audits: [div-exec@model=b400, div-full@model=b400]}
        - {label: FT200, audits: [div-exec@model=ft200, div-full@model=ft200]}

  # Table tab:matrix, its behavior (closure) column: the evidence columns need per-episode
  # losses, which the paper does not print.
  closure:
    template: two-axis
    out: tables/closure.tex
    context:
      behavior_only: true
      blocks:
        - label: ACT (chunk-50)
          note: "executed-slice BRANCH closure vs. 3-retrain floor (conduct axis)"
          rows:
            - {tex: "$\\theta_0$", behavior: closure-act@model=theta0}
            - {label: redirect R200, behavior: closure-act@model=r200}
            - {label: redirect R400, behavior: closure-act@model=r400}
            - {label: ascent B200, behavior: closure-act@model=b200}
            - {label: ascent B400, behavior: closure-act@model=b400}
            - {label: FT200, behavior: closure-act@model=ft200}
        - label: diffusion-PushT (s1000)
          note: "success vs. 5-retrain fleet, 250 rollouts (manifestation channel)"
          behavior_field: value
          rows:
            - {tex: "$\\theta_0$", behavior: closure-pusht-theta0}
            - {label: ascent @0.20 (frozen), behavior: closure-pusht-ascent020}
            - {label: ascent @0.50 (exploratory), behavior: closure-pusht-ascent050}
            - {label: FT200, behavior: closure-pusht-ft200}
        - tex: "$\\pi_{0.5}$ (robot checkpoints)"
          note: "blind-scored success closure vs. ceiling (n = 20 paired; manifestation channel)"
          behavior_field: value
          rows:
            - {tex: "$\\theta_0$", behavior: closure-pi05-theta0}
            - {label: redirect (robot), behavior: closure-pi05-redirect}
            - {label: ascent (robot), behavior: closure-pi05-ascent}
            - {label: FT (robot), behavior: closure-pi05-ft}
