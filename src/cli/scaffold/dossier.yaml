# yaml-language-server: $schema=schemas/dossier.schema.json
# The root of a dossier project. `dossier schema` prints the JSON Schema that editors use to
# complete and check these files (`dossier init` wrote it to schemas/).
dossier: 1                 # format version of the project files
project: my-study          # the release archive is named PROJECT-VERSION
version: "0.1.0"
include:                   # manifest files, as globs relative to this file
  - manifests/*.yaml
# Status markers appended to non-confirmatory table cells (these are the defaults).
markers:
  exploratory: $^\dagger$
  amended: $^\ddagger$
# Environment variables whose values enter every stage key, and tools whose
# `--version` every execution record captures.
env: []
tools: [sh]
