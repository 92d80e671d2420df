# Convenience targets; CI runs .ci/run.
.PHONY: build validate test check campaign schema bench fuzz

build:
	cargo build --release

validate: build
	./target/release/dossier validate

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

# Regenerate the checked-in JSON Schema after changing src/manifest.rs or src/audit_kind.rs.
schema: build
	./target/release/dossier schema > schemas/dossier.schema.json

bench:
	bash bench/validate-scale.sh 20000

fuzz:
	bash fuzz/run.sh 60
