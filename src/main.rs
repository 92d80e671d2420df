//! The `dossier` binary: all of it lives in the library; this only hands over the exit code.

fn main() {
    std::process::exit(dossier::cli::main());
}
