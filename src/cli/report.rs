//! `dossier report` and `dossier verify --report`: the reviewer's HTML page
//! ([`crate::report`]), of a release archive or of the working project.

use std::path::{Path, PathBuf};

use super::Printer;
use super::open::with_project;
use crate::archive::verify::{Archived, Report};
use crate::base::exit_code;
use crate::report::{Origin, build, render};

/// The arguments of `dossier report`.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// Where to write the page (default: standard output).
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
}

/// Renders the page and writes it to `out` (atomically), or to stdout; the exit code of a
/// failure to render or write, `None` when written.
fn write_page(
    printer: &Printer,
    origin: &Origin,
    report: &Report,
    archived: &Archived,
    out: Option<&Path>,
) -> Option<i32> {
    let page = build(origin, report, archived);
    let html = match render(&page) {
        Ok(h) => h,
        Err(e) => {
            printer.error(&format!("cannot render the report: {e:#}"));
            return Some(exit_code::PROBLEMS);
        }
    };
    match out {
        Some(path) => {
            if let Err(e) = crate::base::atomic::write(path, html.as_bytes()) {
                printer.error(&format!("cannot write `{}`: {e}", path.display()));
                return Some(exit_code::USAGE);
            }
            let n = report.findings.len();
            eprintln!(
                "wrote the report to `{}` ({})",
                path.display(),
                if n == 0 {
                    "no finding".to_owned()
                } else {
                    format!("{n} finding{}", if n == 1 { "" } else { "s" })
                }
            );
        }
        None => printer.out(&html),
    }
    None
}

/// `dossier verify ARCHIVE --report PATH`: the page of what this verify checked.
pub(super) fn for_archive(
    printer: &Printer,
    archive: &Path,
    report: &Report,
    archived: Option<&Archived>,
    recompute: bool,
    out: &Path,
) -> Option<i32> {
    // The archive's identity: the sha256 of its tar, as `pack` printed it.
    let identity = crate::archive::pack::identity_of(archive).ok();
    let origin = Origin::Archive {
        name: archive
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        identity,
        recompute,
    };
    let empty = Archived {
        top: report.top.clone(),
        ..Archived::default()
    };
    write_page(
        printer,
        &origin,
        report,
        archived.unwrap_or(&empty),
        Some(out),
    )
}

/// `dossier report [--out PATH]`: the page of the working project, as its release would show.
pub(super) fn report(printer: &Printer, root: Option<&Path>, args: ReportArgs) -> i32 {
    // A relative `--out` is relative to where dossier was started.
    let out = args.out.map(|o| {
        if o.is_absolute() {
            o
        } else {
            std::env::current_dir().map(|d| d.join(&o)).unwrap_or(o)
        }
    });
    with_project(printer, root, false, |project, c| {
        let preview = match crate::archive::pack::preview(&project.root, project, c) {
            Ok(p) => p,
            Err(e) => {
                printer.error(&e);
                return exit_code::PROBLEMS;
            }
        };
        let mut report = preview.report;
        report.warnings.extend(preview.warnings);
        let origin = Origin::Project {
            refusals: preview.refusals,
        };
        write_page(printer, &origin, &report, &preview.archived, out.as_deref())
            .unwrap_or(exit_code::OK)
    })
}
