//! The command line: clap parses raw arguments, [`main`] resolves the project root and
//! dispatches to the command's group. Each group (`init`, `project`, `run`, `ledger`, `stats`,
//! `templates`, `tex`, `archive`) turns its clap arguments into a typed request, calls the
//! library and turns the typed result into output. Data goes to stdout, progress and
//! diagnostics to stderr.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use clap::{CommandFactory, Parser, Subcommand};
use serde::Serialize;

use crate::base::diagnostic::Diagnostic;
use crate::base::exit_code;
use crate::base::source::SourceMap;
use crate::project::loader::ROOT_FILE;

mod archive;
mod init;
mod ledger;
mod open;
mod project;
mod report;
mod run;
mod stats;
mod templates;
mod tex;

#[derive(Parser, Debug)]
#[command(
    name = "dossier",
    version,
    about = "Declarative experiment manifests with enforced pre-registration and provenance",
    propagate_version = true
)]
pub struct Args {
    /// Run as if started in DIR (the project root).
    #[arg(short = 'C', long = "root", global = true, value_name = "DIR")]
    pub root: Option<PathBuf>,
    #[command(subcommand)]
    pub command: Command,
}

/// The commands; the arguments of each are declared in its group's module.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Create a commented example project that validates.
    Init(init::InitArgs),
    /// Check every manifest; report every problem with file:line:col.
    Validate,
    /// List the splits with their sizes and hashes, or show one split's ids.
    Splits(project::SplitsArgs),
    /// Print the DAG of expanded stages.
    Graph(project::GraphArgs),
    /// Run the stale stages (all runs, or those SELECTORs name and what they need).
    Run(run::RunArgs),
    /// Run one stage on a cluster node: what the batch jobs of `run --executor slurm` run.
    Exec(run::ExecArgs),
    /// Say which stages are stale.
    Status(run::StatusArgs),
    /// Freeze a preregistration, amendment or invalidation into the ledger.
    Freeze(ledger::FreezeArgs),
    /// Record an external artifact's content hash in the ledger.
    Record(ledger::IdArgs),
    /// Commit to a secret file with a fresh nonce (kept under `.dossier/seals/`).
    Seal(ledger::IdArgs),
    /// Publish a seal's nonce, once everything blind to it has finished.
    Unseal(ledger::IdArgs),
    /// The ledger: list its entries, verify the chain, sign or time-stamp its head, print its head hash, judge the rules.
    Ledger(ledger::LedgerArgs),
    /// Show one stage (with its effective status), or `prediction ID`.
    Show(project::ShowArgs),
    /// Restore recorded outputs from the cache.
    ///
    /// An output that matches the lock is left alone; a modified one is reported and not
    /// overwritten, unless `--force`. Whatever checkout overwrites is stashed in the cache
    /// (`.dossier/cache/`) first, with a warning naming its path and blake3: a file or a
    /// directory as its content, a symbolic link as its target text. A symbolic link where an
    /// output belongs counts as a missing output (dossier never records one), so it is replaced
    /// without `--force`; the link is replaced, never followed. What cannot be stashed (a
    /// special file, a directory holding a link, an unreadable file) is reported and left as it
    /// is.
    Checkout(run::CheckoutArgs),
    /// Compute one audit statistic on inline numbers.
    Stats(stats::StatsArgs),
    /// Write the release archive: a deterministic BagIt bag in a tar.
    Pack(archive::PackArgs),
    /// Verify a release archive in one streaming pass, without extracting it.
    Verify(archive::VerifyArgs),
    /// Write the reviewer's HTML report of the working project, as its release would show.
    ///
    /// The project is collected as `dossier pack` would archive it (nothing is packed or
    /// written besides the page) and checked as `dossier verify` checks a release; the page
    /// shows the verdict, the checklist, a timeline of the ledger and every execution with the
    /// rules that order them, every stage's status and why, the predictions, every table and
    /// figure value with where it came from, and the findings. One self-contained file: no
    /// script, font, image or style is loaded from anywhere. Exits 0 when the page is written,
    /// whatever it shows (stderr says how many findings); `dossier verify ARCHIVE --report PATH`
    /// writes the same page for a release.
    Report(report::ReportArgs),
    /// Print the JSON Schema of dossier.yaml and manifest files.
    Schema,
    /// List the built-in table and figure templates, or print one (`show NAME`).
    Templates(templates::TemplatesArgs),
    /// Find numbers typed by hand in a paper's LaTeX that equal a computed value.
    ///
    /// Every number of each FILE (and of the files it `\input`s or `\include`s, with or
    /// without `.tex`; a table dossier rendered, a `.tex` with its `.tex.json` beside it, is
    /// skipped) is compared with every value of every audit result: a number with d decimals
    /// equals a value that the tables would print as the same digits at d decimals, or, when
    /// `\%` follows it, whose percentage would (`15.7\%` for 0.157); an integer equals a
    /// whole-number value (`19` of `19/20` for `successes`). The
    /// text every template of the project's tables and figures prints by hand is checked too,
    /// the built-in ones included: its literal text, and the string literals of its `{{ }}` and
    /// `{% %}` and the number literals of its `{{ }}`. Each finding names the value, so
    /// that the number can be written `\dv{...}`, rendered by dossier with its status.
    ///
    /// Not compared: comments; the arguments of `\label`, `\ref`, `\cite`, `\input`,
    /// `\includegraphics`, `\begin`, `\hspace`, ... and option brackets; lengths (`2pt`,
    /// `0.5\linewidth`); integers below 10; years (1900 to 2100); numbers with one significant
    /// digit (0.5, 0.05, 200); section-like numbers (`Table~12`, `Sec.~3.2`, `\S 4`); and the
    /// parts of a result that declare how it was computed (`params`, `bootstrap`, `level`,
    /// `seed`, ...). A line whose comment says `dossier: typed` is allowed.
    ///
    /// Prints `FILE:LINE:COL: ...` for each finding and a summary on stdout; exits 1 if any.
    CheckTex(tex::CheckTexArgs),
    /// Print a shell completion script.
    Completions { shell: clap_complete::Shell },
}

/// Runs the command line; returns the exit code.
pub fn main() -> i32 {
    let args = match Args::try_parse() {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                exit_code::USAGE
            } else {
                exit_code::OK
            };
        }
    };
    dispatch(args)
}

/// Hands each command to its group.
fn dispatch(args: Args) -> i32 {
    let printer = Printer::new();
    let root = args.root.as_deref();
    match args.command {
        Command::Init(a) => init::run(&printer, root, a),
        Command::Validate => project::validate(&printer, root),
        Command::Splits(a) => project::splits(&printer, root, a),
        Command::Graph(a) => project::graph(&printer, root, a),
        Command::Show(a) => project::show(&printer, root, a),
        Command::Schema => project::schema(&printer),
        Command::Run(a) => run::run(&printer, root, a),
        Command::Exec(a) => run::exec(&printer, root, a),
        Command::Status(a) => run::status(&printer, root, a),
        Command::Checkout(a) => run::checkout(&printer, root, a),
        Command::Freeze(a) => ledger::freeze(&printer, root, a),
        Command::Record(a) => ledger::write(&printer, root, ledger::Write::Record, &a.id),
        Command::Seal(a) => ledger::write(&printer, root, ledger::Write::Seal, &a.id),
        Command::Unseal(a) => ledger::write(&printer, root, ledger::Write::Unseal, &a.id),
        Command::Ledger(a) => ledger::ledger(&printer, root, a),
        Command::Stats(a) => stats::run(a, root.unwrap_or(Path::new("."))),
        Command::Templates(a) => templates::run(a),
        Command::CheckTex(a) => tex::check_tex(&printer, root, a),
        Command::Pack(a) => archive::pack(&printer, root, a),
        Command::Verify(a) => archive::verify(&printer, &a),
        Command::Report(a) => report::report(&printer, root, a),
        Command::Completions { shell } => {
            let mut cmd = Args::command();
            let mut script = Vec::new();
            clap_complete::generate(shell, &mut cmd, "dossier", &mut script);
            // A reader that stops early (`| head`) is not an error.
            use std::io::Write;
            let _ = std::io::stdout().write_all(&script);
            exit_code::OK
        }
    }
}

/// Styles diagnostics for stderr: colour only on a terminal and without NO_COLOR.
struct Printer {
    color: bool,
}

impl Printer {
    fn new() -> Printer {
        let no_color = std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty());
        Printer {
            color: !no_color && std::io::stderr().is_terminal(),
        }
    }

    /// Prints rendered diagnostics to stderr.
    fn diagnostics(&self, sources: &SourceMap, diags: &[Diagnostic]) {
        let mut err = std::io::stderr().lock();
        for d in diags {
            let text = d.render(sources);
            let text = if self.color {
                text.replacen("error:", "\x1b[1;31merror\x1b[0m:", 1)
            } else {
                text
            };
            let _ = writeln!(err, "{text}");
        }
    }

    /// Prints `error: MESSAGE` to stderr.
    fn error(&self, message: &str) {
        let mut err = std::io::stderr().lock();
        if self.color {
            let _ = writeln!(err, "\x1b[1;31merror\x1b[0m: {message}");
        } else {
            let _ = writeln!(err, "error: {message}");
        }
    }

    /// Writes `text` to stdout as it is.
    fn out(&self, text: &str) {
        let mut out = std::io::stdout().lock();
        let _ = out.write_all(text.as_bytes());
        let _ = out.flush();
    }

    /// Writes `value` to stdout as pretty JSON and a newline, fields in serde's order.
    fn json<T: Serialize + ?Sized>(&self, value: &T) {
        let mut text = serde_json::to_string_pretty(value).unwrap_or_default();
        text.push('\n');
        self.out(&text);
    }

    /// Writes `value` to stdout as pretty JSON and a newline, the keys of every object (nested
    /// ones too) sorted: it goes through a `serde_json::Value`, whose maps are ordered by key.
    fn json_sorted<T: Serialize + ?Sized>(&self, value: &T) {
        match serde_json::to_value(value) {
            Ok(v) => self.json(&v),
            Err(_) => self.out("\n"),
        }
    }
}

/// The project root: `-C DIR` as given, else the nearest directory upward holding
/// `dossier.yaml`, else the current directory.
fn project_root(explicit: Option<&Path>) -> PathBuf {
    if let Some(dir) = explicit {
        return dir.to_path_buf();
    }
    let cwd = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."));
    let mut dir = cwd.as_path();
    loop {
        if dir.join(ROOT_FILE).is_file() {
            return dir.to_path_buf();
        }
        match dir.parent() {
            Some(p) => dir = p,
            None => return cwd,
        }
    }
}
