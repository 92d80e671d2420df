# yaml-language-server: $schema=../schemas/dossier.schema.json
tables:
  evidence-ladder:
    template: templates/evidence-ladder.tex.j2   # the built-in `evidence-ladder`, as a project file
    out: paper/tables/evidence-ladder.tex
    context:
      rows:
        - {tex: "$\\theta_0$", audit: mia-theta0}
        - {label: "redirect (R200)", audit: mia-r200}
