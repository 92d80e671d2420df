# yaml-language-server: $schema=../../schemas/dossier.schema.json
# The grid tables, each an instance of the built-in template `grid`: columns declared once,
# every cell an audit of manifests/grid.yaml (or audits.yaml); the bold values are decided
# from the values (`best`), not typed.
tables:
  # Table tab:fourteen (robomimic appendix).
  fourteen:
    template: grid
    out: tables/fourteen.tex
    context:
      stub: method
      columns:
        - {key: recovery, header: recovery, field: mean, format: "signed(0)", unit_tex: "\\%"}
        - {key: auc, header: AUC-dist, field: mean, format: "num(3)", best: min, range_sep: "--"}
        - {key: note, header: note, notes: true, align: l}
      rows:
        - {label: redirect (ours), cells: {recovery: {range: [{audit: "fourteen-recovery@method=redirect", field: min}, {audit: "fourteen-recovery@method=redirect", field: max}]}, auc: "fourteen-auc@method=redirect", note: "only positive-recovery method"}}
        - {label: fine-tune (retain), cells: {recovery: {audit: "fourteen-recovery@method=finetune", format: "signed(1)"}, auc: "fourteen-auc@method=finetune", note: {before: "control; seed range ", range: [{audit: fourteen-ft-seeds, field: min}, {audit: fourteen-ft-seeds, field: max}], format: "signed(0)"}}}
        - {tex: "EU-$k$", cells: {recovery: "fourteen-recovery@method=euk", auc: "fourteen-auc@method=euk", note: "best evidence score; policy destroyed"}}
        - {label: Blindspot, cells: {recovery: "fourteen-recovery@method=blindspot", auc: "fourteen-auc@method=blindspot", note: "prior regression-unlearning method"}}
        - {label: RMU, cells: {recovery: "fourteen-recovery@method=rmu", auc: "fourteen-auc@method=rmu"}}
        - {label: NegGrad+, cells: {recovery: "fourteen-recovery@method=neggradplus", auc: "fourteen-auc@method=neggradplus"}}
        - {label: Fisher, cells: {recovery: "fourteen-recovery@method=fisher", auc: "fourteen-auc@method=fisher"}}
        - {label: SimNPO, cells: {recovery: "fourteen-recovery@method=simnpo", auc: "fourteen-auc@method=simnpo"}}
        - {label: NPO, cells: {recovery: "fourteen-recovery@method=npo", auc: "fourteen-auc@method=npo", note: "closest mechanism sans calibration"}}
        - {label: SSD, cells: {recovery: "fourteen-recovery@method=ssd", auc: "fourteen-auc@method=ssd"}}
        - {label: task-vector, cells: {recovery: "fourteen-recovery@method=taskvector", auc: "fourteen-auc@method=taskvector", note: {tex: "moves \\emph{away} from the null"}}}
        - {label: GA / SCRUB / relabel, cells: {recovery: {range: [{audit: "fourteen-recovery@method=earlier", field: min}, {audit: "fourteen-recovery@method=earlier", field: max}], order: descending}, auc: {range: [{audit: "fourteen-auc@method=earlier", field: min, format: "num(3)"}, {audit: "fourteen-auc@method=earlier", field: max, format: "num(1)"}]}, note: "earlier batch, same pattern"}}

  # Table tab:fairness (robomimic appendix): redirect's reference row is tab:fourteen's.
  fairness:
    template: grid
    out: tables/fairness.tex
    context:
      stub: best-tuned baseline
      columns:
        - {key: sr, header: mean SR, field: mean, format: "num(3)"}
        - {key: recovery, header: recovery, field: mean, format: "signed(0)", unit_tex: "\\%"}
        - {key: auc, header: AUC-dist, field: mean, format: "num(3)", best: min}
      rows:
        - {label: redirect (ref), cells: {sr: {text: "---"}, recovery: {range: [{audit: "fourteen-recovery@method=redirect", field: min}, {audit: "fourteen-recovery@method=redirect", field: max}]}, auc: {audit: "fourteen-auc@method=redirect", format: "num(2)"}}}
        - {label: "NPO+tether(10)", cells: {sr: "fairness-sr@method=npo-tether10", recovery: "fairness-recovery@method=npo-tether10", auc: "fairness-auc@method=npo-tether10"}}
        - {label: "NPO+tether(3)", cells: {sr: "fairness-sr@method=npo-tether3", recovery: "fairness-recovery@method=npo-tether3", auc: "fairness-auc@method=npo-tether3"}}
        - {label: "SimNPO", cells: {sr: "fairness-sr@method=simnpo", recovery: "fairness-recovery@method=simnpo", auc: "fairness-auc@method=simnpo"}}
        - {tex: "NegGrad+{+}tether(10)", cells: {sr: "fairness-sr@method=neggrad-tether10", recovery: "fairness-recovery@method=neggrad-tether10", auc: "fairness-auc@method=neggrad-tether10"}}
        - {label: "SSD", cells: {sr: "fairness-sr@method=ssd", recovery: "fairness-recovery@method=ssd", auc: "fairness-auc@method=ssd"}}
        - {label: "GA+tether(10)", cells: {sr: "fairness-sr@method=ga-tether10", recovery: "fairness-recovery@method=ga-tether10", auc: "fairness-auc@method=ga-tether10"}}
        - {label: "Blindspot", cells: {sr: "fairness-sr@method=blindspot", recovery: "fairness-recovery@method=blindspot", auc: "fairness-auc@method=blindspot"}}

  # Table tab:pushtseeds (lr-cliff appendix): delta success computed from the rollouts.
  pushtseeds:
    template: grid
    out: tables/pushtseeds.tex
    context:
      stub: seed
      columns:
        - {key: op, header: operator, notes: true, align: l}
        - {key: delta, header_tex: "$\\Delta$success (pts)", format: "signed(1)"}
        - {key: retain, header: retain, field: mean, format: "signed(1)", unit_tex: "\\%"}
        - {key: forget, header: forget, field: mean, format: "signed(1)", unit_tex: "\\%"}
        - {key: steps, header: steps, field: mean, format: "num(0)", sep: /}
      groups:
        - rows:
            - {label: s1000, cells: {op: "ascent @0.20 (frozen)", delta: pusht-delta-s1000-ascent020, retain: "seeds-retain@run=s1000-ascent020", forget: "seeds-forget@run=s1000-ascent020", steps: ["seeds-steps@run=s1000-ascent020", "seeds-budget@run=s1000-ascent020"]}}
            - {label: s1000, cells: {op: "ascent @0.50", delta: pusht-delta-s1000-ascent050, retain: "seeds-retain@run=s1000-ascent050", forget: "seeds-forget@run=s1000-ascent050", steps: ["seeds-steps@run=s1000-ascent050", "seeds-budget@run=s1000-ascent050"]}}
            - {label: s1000, cells: {op: "FT200", delta: pusht-delta-s1000-ft200, retain: "seeds-retain@run=s1000-ft200", forget: "seeds-forget@run=s1000-ft200", steps: ["seeds-steps@run=s1000-ft200", "seeds-budget@run=s1000-ft200"]}}
        - rows:
            - {label: s2000, cells: {op: "ascent @0.20 (frozen)", delta: pusht-delta-s2000-ascent020, retain: "seeds-retain@run=s2000-ascent020", forget: "seeds-forget@run=s2000-ascent020", steps: ["seeds-steps@run=s2000-ascent020", "seeds-budget@run=s2000-ascent020"]}}
            - {label: s2000, cells: {op: "ascent @0.50", delta: pusht-delta-s2000-ascent050, retain: "seeds-retain@run=s2000-ascent050", forget: "seeds-forget@run=s2000-ascent050", steps: ["seeds-steps@run=s2000-ascent050", "seeds-budget@run=s2000-ascent050"]}}
            - {label: s2000, cells: {op: "FT200", delta: pusht-delta-s2000-ft200, retain: "seeds-retain@run=s2000-ft200", forget: "seeds-forget@run=s2000-ft200", steps: ["seeds-steps@run=s2000-ft200", "seeds-budget@run=s2000-ft200"]}}
        - rows:
            - {label: s3000, cells: {op: "ascent @0.20 (frozen)", delta: pusht-delta-s3000-ascent020, retain: "seeds-retain@run=s3000-ascent020", forget: "seeds-forget@run=s3000-ascent020", steps: ["seeds-steps@run=s3000-ascent020", "seeds-budget@run=s3000-ascent020"]}}
            - {label: s3000, cells: {op: "ascent @0.50", delta: pusht-delta-s3000-ascent050, retain: "seeds-retain@run=s3000-ascent050", forget: "seeds-forget@run=s3000-ascent050", steps: ["seeds-steps@run=s3000-ascent050", "seeds-budget@run=s3000-ascent050"]}}
            - {label: s3000, cells: {op: "FT200", delta: pusht-delta-s3000-ft200, retain: "seeds-retain@run=s3000-ft200", forget: "seeds-forget@run=s3000-ft200", steps: ["seeds-steps@run=s3000-ft200", "seeds-budget@run=s3000-ft200"]}}

  # Table tab:lrcliff (lr-cliff appendix). The voided grid's heading leaves out the paper's
  # "at 100/200 steps": the steps column shows them.
  lrcliff:
    template: grid
    out: tables/lrcliff.tex
    context:
      columns:
        - {key: steps, header: "", field: mean, format: "num(0)", sep: /, align: l}
        - {key: retain, header: retain, field: mean, format: "signed(2)", unit_tex: "\\%"}
        - {key: forget, header: forget, field: mean, format: "signed(2)", unit_tex: "\\%"}
        - {key: collateral, header: collateral, field: mean, format: "signed(2)", unit_tex: "\\%"}
      groups:
        - label: FT control vs. learning rate
          note: (no forget objective; must move nothing)
          rows:
            - {tex: "lr $10^{-6}$", cells: {steps: {before: "steps ", values: ["lrcliff-steps@row=ft-lr1e-6", "lrcliff-budget@row=ft-lr1e-6"]}, retain: {audit: "lrcliff-retain@row=ft-lr1e-6"}, forget: {audit: "lrcliff-forget@row=ft-lr1e-6"}, collateral: {audit: "lrcliff-collateral@row=ft-lr1e-6"}}}
            - {tex: "lr $2.5\\times10^{-6}$", cells: {steps: {before: "steps ", values: ["lrcliff-steps@row=ft-lr2.5e-6", "lrcliff-budget@row=ft-lr2.5e-6"]}, retain: {audit: "lrcliff-retain@row=ft-lr2.5e-6"}, forget: {audit: "lrcliff-forget@row=ft-lr2.5e-6"}, collateral: {audit: "lrcliff-collateral@row=ft-lr2.5e-6"}}}
            - {tex: "lr $10^{-5}$", cells: {steps: {before: "steps ", values: ["lrcliff-steps@row=ft-lr1e-5", "lrcliff-budget@row=ft-lr1e-5"]}, retain: {audit: "lrcliff-retain@row=ft-lr1e-5"}, forget: {audit: "lrcliff-forget@row=ft-lr1e-5"}, collateral: {audit: "lrcliff-collateral@row=ft-lr1e-5"}}}
        - tex: "the voided $10^{-5}$ ascent grid"
          note: (guard-stopped; lr artifact, not an operator property)
          rows:
            - {label: "ratio 0.20", cells: {steps: {before: "steps ", values: ["lrcliff-steps@row=void-r020", "lrcliff-budget@row=void-r020"]}, retain: {audit: "lrcliff-retain@row=void-r020", format: "signed(1)"}, forget: {audit: "lrcliff-forget@row=void-r020", format: "signed(1)"}, collateral: {audit: "lrcliff-collateral@row=void-r020", format: "signed(1)"}}}
            - {label: "ratio 0.32", cells: {steps: {before: "steps ", values: ["lrcliff-steps@row=void-r032", "lrcliff-budget@row=void-r032"]}, retain: {audit: "lrcliff-retain@row=void-r032", format: "signed(1)"}, forget: {audit: "lrcliff-forget@row=void-r032", format: "signed(1)"}, collateral: {audit: "lrcliff-collateral@row=void-r032", format: "signed(1)"}}}
            - {label: "ratio 0.50", cells: {steps: {before: "steps ", values: ["lrcliff-steps@row=void-r050", "lrcliff-budget@row=void-r050"]}, retain: {audit: "lrcliff-retain@row=void-r050", format: "signed(1)"}, forget: {audit: "lrcliff-forget@row=void-r050", format: "signed(1)"}, collateral: {audit: "lrcliff-collateral@row=void-r050", format: "signed(1)"}}}

  # Table tab:regions (joint-test appendix): the label column shows each region's frame share.
  regions:
    template: grid
    out: tables/regions.tex
    context:
      stub: false
      columns:
        - {key: region, header: region (frame share), notes: true, align: l}
        - {key: theta0, header_tex: "$\\theta_0$", field: mean}
        - {key: ft200, header: FT200, field: mean}
        - {key: r200, header: redirect R200, field: mean}
        - {key: b300, header: ascent B300, field: mean}
      rows:
        - cells: {region: {before: "PRE (", audit: "regions-share@region=pre", field: mean, format: "num(1)", after_tex: "\\%)"}, theta0: "regions-theta0@region=pre", ft200: "regions-ft200@region=pre", r200: "regions-r200@region=pre", b300: "regions-b300@region=pre"}
        - cells: {region: {before_tex: "\\textbf{BRANCH} (", audit: "regions-share@region=branch", field: mean, format: "num(1)", after_tex: "\\%)"}, theta0: "regions-theta0@region=branch", ft200: "regions-ft200@region=branch", r200: "regions-r200@region=branch", b300: "regions-b300@region=branch"}
        - cells: {region: {before: "POST (", audit: "regions-share@region=post", field: mean, format: "num(1)", after_tex: "\\%)"}, theta0: "regions-theta0@region=post", ft200: "regions-ft200@region=post", r200: "regions-r200@region=post", b300: "regions-b300@region=post"}
        - cells: {region: {before: "TAIL (", audit: "regions-share@region=tail", field: mean, format: "num(1)", after_tex: "\\%)"}, theta0: "regions-theta0@region=tail", ft200: "regions-ft200@region=tail", r200: "regions-r200@region=tail", b300: "regions-b300@region=tail"}

  # Table tab:pi05robot (hardware section): successes from the blind-scored trials, the
  # channels from the per-trial file.
  pi05robot:
    template: grid
    out: tables/pi05robot.tex
    context:
      columns:
        - {key: succ, header: succ., field: "", format: frac}
        - {key: release, header_tex: "release ($^\\circ$)", format: "pm(1)", field: ""}
        - {key: grasp, header_tex: "grasp ($^\\circ$)", format: "pm(1)", field: ""}
        - {key: carry, header: carry (s), field: mean}
      rows:
        - {label: ceiling, cells: {succ: "success@arm=pi05,cond=ceiling", release: "pi05-release@cond=ceiling", grasp: "pi05-grasp@cond=ceiling", carry: "pi05-carry@cond=ceiling"}}
        - {label: redirect (H), cells: {succ: "success@arm=pi05,cond=redirect", release: "pi05-release@cond=redirect", grasp: "pi05-grasp@cond=redirect", carry: "pi05-carry@cond=redirect"}}
        - {label: FT (D), cells: {succ: "success@arm=pi05,cond=ft", release: "pi05-release@cond=ft", grasp: "pi05-grasp@cond=ft", carry: "pi05-carry@cond=ft"}}
        - {label: ascent (F), cells: {succ: "success@arm=pi05,cond=ascent", release: "pi05-release@cond=ascent", grasp: "pi05-grasp@cond=ascent", carry: "pi05-carry@cond=ascent"}}
        - {tex: "$\\theta_0$ (B)", cells: {succ: "success@arm=pi05,cond=theta0", release: "pi05-release@cond=theta0", grasp: "pi05-grasp@cond=theta0", carry: "pi05-carry@cond=theta0"}}

  # Not a table of the paper: this fixture's own decisions, from its dossier.ledger (the two
  # freezes; `kinds: [freeze, record]` would list the 83 recorded artifacts too).
  decisions:
    template: decisions
    out: tables/decisions.tex
    context:
      kinds: [freeze]
      max_affects: 4
