//! Opening the project a command works on: reading the manifests, validating them (or taking
//! the plan cache's campaign), checking them against the ledger, and building the executor,
//! with the freshness snapshot's fast answer when every run is up to date. Every problem is
//! printed here; a command's body sees only a valid campaign.

use std::path::Path;

use super::{Printer, project_root};
use crate::base::diagnostic::Diagnostic;
use crate::base::exit_code;
use crate::project::campaign::Campaign;
use crate::project::loader::{self, Project};
use crate::run::executor::Executor;

/// How a command answers when the freshness snapshot says every run is up to date
/// ([`crate::store::fresh`]); `run_lock`: only while holding the project lock.
pub(super) struct Fast<'a> {
    pub run_lock: bool,
    pub answer: &'a dyn Fn(crate::store::fresh::UpToDate) -> i32,
}

/// Runs `f` with an executor over the valid campaign of the project (or `fast`'s answer, when
/// it applies). The executor's state (lock, stat cache) loads on a second thread while the
/// manifests are read.
pub(super) fn with_executor(
    printer: &Printer,
    root: Option<&Path>,
    fast: Option<Fast<'_>>,
    f: impl FnOnce(&mut Executor<'_>) -> Result<i32, crate::run::executor::Problem>,
) -> i32 {
    let root = project_root(root);
    let loaded = loader::read(&root);
    let digest = crate::store::plan_cache::digest(&loaded.sources);
    if let Some(fast) = fast
        && loaded.diagnostics.is_empty()
        && loaded.project.is_some()
    {
        let lock = fast
            .run_lock
            .then(|| crate::run::executor::RunLock::try_acquire(&root));
        if !matches!(lock, Some(None))
            && let Some(counts) = crate::store::fresh::check(&root, &digest)
        {
            let code = (fast.answer)(counts);
            std::mem::forget(loaded);
            return code;
        }
    }
    let plan = digest.clone();
    std::thread::scope(|scope| {
        let state = scope.spawn(|| crate::run::executor::State::load(&root));
        with_loaded(printer, &root, loaded, digest, true, None, |project, c| {
            let state = state
                .join()
                .unwrap_or_else(|_| crate::run::executor::State::load(&project.root));
            let clock: std::sync::Arc<dyn crate::base::clock::Clock> =
                std::sync::Arc::new(crate::base::clock::SystemClock);
            let mut ex = match Executor::new(&project.root, c, &project.config, clock, state) {
                Ok(ex) => ex,
                Err(p) => {
                    printer.error(&p.0);
                    return exit_code::PROBLEMS;
                }
            };
            ex.snapshot_plan = Some(plan);
            let code = match f(&mut ex) {
                Ok(code) => code,
                Err(p) => {
                    printer.error(&p.0);
                    exit_code::PROBLEMS
                }
            };
            std::mem::forget(ex);
            code
        })
    })
}

/// [`with_project`] for a command that needs only the campaign (the plan cache's, if fresh).
pub(super) fn with_campaign(
    printer: &Printer,
    root: Option<&Path>,
    f: impl FnOnce(&Campaign) -> i32,
) -> i32 {
    with_project(printer, root, true, |_, c| f(c))
}

/// Loads and validates the project (or takes the plan cache's campaign when `cached` and
/// nothing it depends on changed), printing every problem; runs `f` on a valid campaign.
pub(super) fn with_project(
    printer: &Printer,
    root: Option<&Path>,
    cached: bool,
    f: impl FnOnce(&Project, &Campaign) -> i32,
) -> i32 {
    let root = project_root(root);
    let loaded = loader::read(&root);
    let digest = crate::store::plan_cache::digest(&loaded.sources);
    with_loaded(printer, &root, loaded, digest, cached, None, f)
}

/// [`with_project`] for `dossier freeze AMENDMENT`: what the amendment `pending` commits
/// counts as committed while the campaign is checked (never cached: the freeze may not happen).
pub(super) fn with_project_pending(
    printer: &Printer,
    root: Option<&Path>,
    pending: &str,
    f: impl FnOnce(&Project, &Campaign) -> i32,
) -> i32 {
    let root = project_root(root);
    let loaded = loader::read(&root);
    let digest = crate::store::plan_cache::digest(&loaded.sources);
    with_loaded(printer, &root, loaded, digest, false, Some(pending), f)
}

/// The rules validation checks against the ledger: R2 (frozen documents unchanged) and R6's
/// static half (no blind run reads its sealed file).
fn decision_rules(root: &Path, c: &mut Campaign, pending: Option<&str>) -> Vec<Diagnostic> {
    let ledger = match crate::ledger::chain::Ledger::load(root) {
        Ok(l) => l,
        Err(e) => return vec![Diagnostic::new(e.to_string())],
    };
    let mut diags = crate::ledger::rules::check_frozen(root, c, &ledger, pending);
    diags.extend(crate::ledger::rules::check_blind(c));
    diags
}

/// [`with_project`] once the manifests are read.
fn with_loaded(
    printer: &Printer,
    root: &Path,
    loaded: loader::Loaded,
    digest: String,
    cached: bool,
    pending: Option<&str>,
    f: impl FnOnce(&Project, &Campaign) -> i32,
) -> i32 {
    if cached
        && loaded.diagnostics.is_empty()
        && let Some(project) = &loaded.project
        && let Some(campaign) = crate::store::plan_cache::lookup(root, &digest)
    {
        let code = f(project, &campaign);
        // The process exits right after this; freeing a 20,000-stage campaign piece by
        // piece would cost a tenth of the run, so the memory goes back with the process.
        std::mem::forget(campaign);
        std::mem::forget(loaded);
        return code;
    }
    let mut loaded = loader::parse(loaded);
    let mut diags = std::mem::take(&mut loaded.diagnostics);
    let campaign = match &loaded.project {
        Some(project) if diags.is_empty() => {
            let (mut campaign, more) =
                crate::project::validator::validate(project, &mut loaded.sources);
            diags.extend(more);
            if let Some(c) = campaign.as_mut()
                && diags.is_empty()
            {
                diags.extend(decision_rules(root, c, pending));
            }
            campaign
        }
        _ => None,
    };
    if !diags.is_empty() || campaign.is_none() {
        printer.diagnostics(&loaded.sources, &diags);
        let n = diags.len();
        printer.error(&format!(
            "validation found {n} problem{}",
            if n == 1 { "" } else { "s" }
        ));
        return exit_code::PROBLEMS;
    }
    // A campaign checked with an amendment's forms counted as committed is not what later
    // commands may assume.
    let campaign = match pending {
        None => campaign.map(|c| crate::store::plan_cache::store(root, &digest, c)),
        Some(_) => campaign,
    };
    let code = match (&loaded.project, &campaign) {
        (Some(p), Some(c)) => f(p, c),
        _ => exit_code::PROBLEMS,
    };
    std::mem::forget(campaign);
    std::mem::forget(loaded);
    code
}
