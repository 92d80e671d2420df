//! `dossier templates`: list the built-in table and figure templates, or print one to copy and adapt.
//! The templates are those of `templates/`, embedded in the binary.

use std::io::Write;

use clap::Subcommand;

use crate::base::exit_code;
use crate::project::builtins;

/// The arguments of `dossier templates`.
#[derive(clap::Args, Debug)]
pub struct TemplatesArgs {
    #[command(subcommand)]
    action: Option<TemplatesAction>,
}

/// What `dossier templates` does besides listing them.
#[derive(Subcommand, Debug)]
pub enum TemplatesAction {
    /// Print a built-in template's source.
    Show { name: String },
}

/// Runs `dossier templates [show NAME]`; data goes to stdout, an unknown name to stderr.
pub(super) fn run(args: TemplatesArgs) -> i32 {
    let mut out = std::io::stdout().lock();
    match args.action {
        None => {
            let all = builtins::builtins();
            let width = all.iter().map(|b| b.name.len()).max().unwrap_or(0);
            for (figures, heading) in [(false, "tables:"), (true, "figures:")] {
                if figures {
                    let _ = writeln!(out);
                }
                let _ = writeln!(out, "{heading}");
                for b in all.iter().filter(|b| b.figure == figures) {
                    let name = b.name;
                    let _ = writeln!(out, "  {name:width$}  {}", builtins::description(b.source));
                    let keys = builtins::context_keys(b.source);
                    if !keys.is_empty() {
                        let _ = writeln!(out, "  {:width$}  context: {}", "", keys.join(", "));
                    }
                }
            }
            let _ = writeln!(
                out,
                "\n`dossier templates show NAME` prints one, with what each context key means."
            );
            exit_code::OK
        }
        Some(TemplatesAction::Show { name }) => match builtins::builtin(&name) {
            Some(source) => {
                let _ = out.write_all(source.as_bytes());
                exit_code::OK
            }
            None => {
                let names = builtins::builtins().iter().map(|b| b.name);
                let mut msg = format!("error: no built-in template `{name}`");
                match crate::base::diagnostic::did_you_mean(&name, names) {
                    Some(h) => msg.push_str(&format!("\n  = hint: {h}")),
                    None => msg.push_str("\n  = hint: `dossier templates` lists them"),
                }
                eprintln!("{msg}");
                exit_code::USAGE
            }
        },
    }
}
