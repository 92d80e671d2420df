# The reproducibility statement as checkable items: `dossier verify` checks each one against
# the release archive (`dossier pack` refuses to write an archive that would fail one).
# `require` names kinds (splits, preregistrations, amendments, records, invalidated-runs,
# seals, tables, audits) that must be present, or globs that must match an archived file.
items:
  - id: prereg-text
    text: The pre-registration is frozen and its text is released.
    require: [preregistrations, "prereg/*.md"]
  - id: computed-tables
    text: Every table is rendered from audit results computed from recorded runs.
    require: [tables, audits, records]
