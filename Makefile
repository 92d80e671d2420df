# Convenience targets; CI runs .ci/run.
.PHONY: build validate test check campaign schema bench fuzz tables paper paper-tables figure-png report-png

DOSSIER := ./target/release/dossier
# The paper `make paper` builds: paper/main.tex unless given (`make paper PAPER=x.tex`); the
# other paper/*.tex are its inputs (values.tex) or figure-png's page (figure.tex).
PAPER ?= $(wildcard paper/main.tex)

build:
	cargo build --release

validate: build
	$(DOSSIER) validate

# `dossier run` renders every table (paper/tables/ for the root project) once its audits ran.
tables: build
	$(DOSSIER) run

# The tables, figures and values with no placeholder (--strict), then the paper itself with
# latexmk, when there is one. It fails on a LaTeX error, on a \dv{key} that is not defined or
# whose value is missing (dossier's LaTeX warnings) and on an undefined reference.
paper: build
	$(DOSSIER) run --strict
	@if [ -z "$(strip $(PAPER))" ]; then \
	  echo "make paper: no paper/main.tex here, so only the tables were built (give one: make paper PAPER=path/to/paper.tex)"; \
	elif ! command -v latexmk >/dev/null 2>&1; then \
	  echo "make paper: latexmk is not installed (apt-get install latexmk texlive-pictures); the tables are rendered, the paper is not" >&2; \
	  exit 1; \
	else \
	  for tex in $(PAPER); do \
	    latexmk -pdf -cd -interaction=nonstopmode -halt-on-error "$$tex" || exit 1; \
	    log="$${tex%.tex}.log"; \
	    if grep -q -e 'Package dossier Warning' -e 'LaTeX Warning: Reference' -e 'LaTeX Warning: There were undefined references' "$$log"; then \
	      echo "make paper: $$tex: a value or reference is undefined or missing ($$log):" >&2; \
	      grep -A1 -e 'Package dossier Warning' -e 'LaTeX Warning: Reference' "$$log" >&2; \
	      exit 1; \
	    fi; \
	    echo "make paper: $${tex%.tex}.pdf"; \
	  done; \
	fi

# docs/figure.png, the README's figure: the divergence profile of paper/figures/ alone on a page
# of its size (paper/figure.tex), rendered at 200 dpi.
figure-png: build
	$(DOSSIER) run --strict
	@tmp=$$(mktemp -d) && trap 'rm -rf "$$tmp"' EXIT && \
	  (cd paper && pdflatex -interaction=nonstopmode -halt-on-error -output-directory "$$tmp" figure.tex >"$$tmp/out.txt") \
	  || { tail -n 20 "$$tmp/out.txt" >&2; exit 1; }; \
	  pdftoppm -r 200 -png -singlefile "$$tmp/figure.pdf" docs/figure && echo "make figure-png: docs/figure.png"

# The reviewer's report of the example campaign's release, its top (verdict, checklist,
# timeline) rendered into docs/report.png by headless Chromium (Debian: chromium).
CHROMIUM ?= chromium
report-png: build
	$(DOSSIER) run --strict
	@tmp=$$(mktemp -d) && trap 'rm -rf "$$tmp"' EXIT && \
	  $(DOSSIER) pack --out "$$tmp/release.tar" && \
	  $(DOSSIER) verify "$$tmp/release.tar" --recompute --tsa-ca examples/toybc/demo-tsa-ca.pem --report "$$tmp/report.html" && \
	  $(CHROMIUM) --headless --no-sandbox --disable-gpu --no-first-run --disable-background-networking \
	    --disable-component-update --disable-sync --hide-scrollbars --user-data-dir="$$tmp/profile" \
	    --window-size=1280,2960 --screenshot="$$tmp/report.png" "file://$$tmp/report.html" 2>/dev/null && \
	  cp "$$tmp/report.png" docs/report.png && echo "make report-png: docs/report.png"

# The fixture that recomputes the paper's tables from transcribed inputs (examples/paper-tables);
# --strict: a placeholder fails.
paper-tables: build
	$(DOSSIER) -C examples/paper-tables run --strict

test:
	cargo test

check:
	cargo fmt --all -- --check
	cargo clippy --all-targets -- -D warnings
	cargo fmt --manifest-path examples/toybc/Cargo.toml -- --check
	cargo clippy --manifest-path examples/toybc/Cargo.toml --target-dir target --all-targets -- -D warnings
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
