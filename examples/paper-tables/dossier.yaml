# yaml-language-server: $schema=../../schemas/dossier.schema.json
# The paper's tables, recomputed: external artifacts transcribed from the paper
# (demonstration-unlearning.tex; see README.md and tools/transcribe.py), audits
# over them, and the trials, PushT gate, floor and closure tables rendered from the audits.
dossier: 1
project: paper-tables
version: "0.1.0"
include:
  - manifests/*.yaml
markers:
  exploratory: $^\dagger$
