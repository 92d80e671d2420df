# Convenience targets; CI runs .ci/run.
.PHONY: build validate test check campaign schema bench fuzz tables paper paper-tables

DOSSIER := ./target/release/dossier
# The paper `make paper` builds: every paper/*.tex unless given (`make paper PAPER=x.tex`).
PAPER ?= $(wildcard paper/*.tex)

build:
	cargo build --release

validate: build
	$(DOSSIER) validate

# `dossier run` renders every table (paper/tables/ for the root project) once its audits ran.
tables: build
	$(DOSSIER) run

# The tables, then the paper itself with latexmk, when there is one.
paper: tables
	@if [ -z "$(strip $(PAPER))" ]; then \
	  echo "make paper: no paper/*.tex here, so only the tables were built (give one: make paper PAPER=path/to/paper.tex)"; \
	elif ! command -v latexmk >/dev/null 2>&1; then \
	  echo "make paper: latexmk is not installed (apt-get install latexmk); the tables are rendered, the paper is not" >&2; \
	  exit 1; \
	else \
	  for tex in $(PAPER); do latexmk -pdf -cd -interaction=nonstopmode -halt-on-error "$$tex" || exit 1; done; \
	fi

# The fixture that recomputes the paper's tables from transcribed inputs (examples/paper-tables);
# --strict: a placeholder fails.
paper-tables: build
	$(DOSSIER) -C examples/paper-tables run --strict

test:
	cargo test

check:
	cargo fmt --all -- --check
	cargo clippy --all-targets -- -D warnings
	cargo clippy -p toybc --all-targets -- -D warnings
	cargo test

# The example campaign (README, "The example campaign").
campaign:
	cargo run --release -- run --strict

# Regenerate the checked-in JSON Schema after changing src/project/manifest.rs or src/project/kinds.rs.
schema: build
	$(DOSSIER) schema > schemas/dossier.schema.json

bench:
	bash bench/validate-scale.sh 20000

fuzz:
	bash fuzz/run.sh 60
