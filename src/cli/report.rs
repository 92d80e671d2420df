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

/// The sha256 of the regular file at `path` (`None` for a pipe, or when it cannot be read).
fn file_sha256(path: &Path) -> Option<String> {
    if !std::fs::metadata(path).ok()?.is_file() {
        return None;
    }
    crate::store::hashing::both_file(path).ok()?.sha256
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
    let n = report.findings.len();
    let said = if n == 0 {
        "no finding".to_owned()
    } else {
        format!("{n} finding{}", if n == 1 { "" } else { "s" })
    };
    match out {
        Some(path) => {
            if let Err(e) = write_file(path, html.as_bytes()) {
                printer.error(&format!("cannot write `{}`: {e}", path.display()));
                return Some(exit_code::USAGE);
            }
            eprintln!("wrote the report to `{}` ({said})", path.display());
        }
        None => {
            printer.out(&html);
            eprintln!("wrote the report to standard output ({said})");
        }
    }
    None
}

/// Why the page cannot go to `out`, checked before anything is verified: its directory must
/// exist, and it must not be the archive under review (nor a directory).
pub(super) fn check_destination(out: &Path, archive: Option<&Path>) -> Result<(), String> {
    let dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(format!(
            "cannot write the report to `{}`: `{}` is not a directory",
            out.display(),
            dir.display()
        ));
    }
    if out.as_os_str() == "-" {
        return Err(
            "`-` is no file: give the page a path (standard output is `--json`'s, or `dossier report`'s without `--out`)".to_owned(),
        );
    }
    if let Some(archive) = archive
        && let (Ok(a), Ok(o)) = (archive.canonicalize(), out.canonicalize())
        && a == o
    {
        return Err(format!(
            "`--report {}` is the archive under review: the page would replace it",
            out.display()
        ));
    }
    // Only a page is replaced: an existing file that is not one (a lock, a ledger, a
    // manifest, the archive) is never overwritten by a typo.
    if out.is_file() {
        let head = std::fs::File::open(out).and_then(|mut f| {
            use std::io::Read as _;
            let mut b = [0u8; 15];
            let n = f.read(&mut b)?;
            Ok(b[..n].to_vec())
        });
        if head.as_deref().ok() != Some(b"<!DOCTYPE html>".as_slice()) {
            return Err(format!(
                "`{}` exists and is not an HTML page: the report replaces only an earlier page",
                out.display()
            ));
        }
    }
    if out.is_dir() {
        return Err(format!(
            "cannot write the report to `{}`: it is a directory",
            out.display()
        ));
    }
    Ok(())
}

/// Writes `bytes` to `path` through a temporary file in its directory, renamed over it.
fn write_file(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write as _;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    // An ordinary file: what `File::create` would give (0666 less the umask), not the
    // temporary file's 0600.
    let mut builder = tempfile::Builder::new();
    builder.prefix(".dossier-report-");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = builder.tempfile_in(dir)?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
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
    // The archive's identity: the sha256 of its tar as `pack` printed it, hashed in the very
    // pass that verified it.
    let identity = archived.and_then(|a| a.identity.clone());
    // An archive rejected before its end has no tar identity; the file's own sha256 is still
    // what a reviewer compares a download with (a regular file can be read again).
    let file_sha256 = match identity {
        Some(_) => None,
        None => file_sha256(archive),
    };
    let origin = Origin::Archive {
        name: archive
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        identity,
        file_sha256,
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
    // A relative `--out` is relative to where dossier was started; `-` is standard output.
    let out = args.out.filter(|o| o.as_os_str() != "-").map(|o| {
        if o.is_absolute() {
            o
        } else {
            std::env::current_dir().map(|d| d.join(&o)).unwrap_or(o)
        }
    });
    if let Some(o) = &out
        && let Err(e) = check_destination(o, None)
    {
        printer.error(&e);
        return exit_code::USAGE;
    }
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
