# yaml-language-server: $schema=schemas/dossier.schema.json
# The example campaign shipped with dossier: a demonstration-unlearning study in miniature,
# declared after the paper it was first built for (five conditions, one audit, four statuses).
dossier: 1
project: toy-unlearning
version: "0.1.0"
include:
  - manifests/*.yaml
markers:
  exploratory: $^\dagger$
  amended: $^\ddagger$
tools: [sh, cargo, rustc]
