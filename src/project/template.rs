//! Templating of manifest string fields.
//!
//! String fields of runs, audits and tables are minijinja templates rendered strictly: an
//! undefined variable is an error. Templates see the matrix variables, `params`, `outs`,
//! `deps`, and four functions: `split(name)` (the path of the generated id list of a split),
//! `out(selector, name)` (another run's output path, which adds a DAG edge),
//! `artifact(id)` (a declared external artifact's path) and `freeze_seed(prereg[, salt])` (a
//! 63-bit integer derived from the preregistration's freeze entry: [`freeze_seed`]). `out()` returns a list exactly when its
//! selector contains a glob character; a list inserted into a template renders as
//! shell-quoted words separated by spaces.
//!
//! Functions report what they were asked for through a shared [`CallLog`], so the validator
//! learns a stage's edges and used splits from rendering itself, and gets structured errors
//! (with hints) instead of minijinja's generic ones.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::sync::{Arc, Mutex, MutexGuard};

use minijinja::value::Value;
use minijinja::{Environment, Error, ErrorKind, UndefinedBehavior};

use crate::base::diagnostic::did_you_mean;
use crate::project::selector::{Selector, StageIndex};

/// Where generated split lists live, relative to the project root.
pub const SPLITS_DIR: &str = ".dossier/splits";

/// The path `split(name)` returns.
pub fn split_path(name: &str) -> String {
    format!("{SPLITS_DIR}/{name}.txt")
}

/// Names every template may use besides the stage's own variables.
pub const FUNCTIONS: [&str; 4] = ["split", "out", "artifact", "freeze_seed"];

/// The domain tag of `freeze_seed`.
pub const FREEZE_SEED_TAG: &[u8] = b"dossier-freeze-seed-v1\0";

/// `freeze_seed(id, salt)` of a preregistration whose freeze entry hashes to `hash` (64
/// lowercase hex): the first 8 bytes of `sha256(FREEZE_SEED_TAG ‖ hash ‖ "\0" ‖ salt)`, read
/// big-endian, shifted right by one bit (a 63-bit integer, so it fits every signed 64-bit
/// seed argument).
pub fn freeze_seed(hash: &str, salt: &str) -> u64 {
    use sha2::{Digest as _, Sha256};
    let mut h = Sha256::new();
    h.update(FREEZE_SEED_TAG);
    h.update(hash.as_bytes());
    h.update(b"\0");
    h.update(salt.as_bytes());
    let d = h.finalize();
    let mut first = [0u8; 8];
    first.copy_from_slice(&d[..8]);
    u64::from_be_bytes(first) >> 1
}

/// The freeze entries of a ledger's text, read without verifying it: preregistration id → the
/// hash of its first `freeze` entry (sha256 of the entry's line).
pub fn freezes_of(ledger: &str) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    for line in ledger.lines() {
        let Ok(v) = serde_json::from_str::<serde_json::Value>(line) else {
            break;
        };
        if v.get("kind").and_then(|k| k.as_str()) == Some("freeze")
            && let Some(id) = v.get("id").and_then(|i| i.as_str())
        {
            out.entry(id.to_owned())
                .or_insert_with(|| crate::base::canonical::sha256_hex(line.as_bytes()));
        }
    }
    out
}

/// What a command renders for `freeze_seed` of a preregistration not frozen yet: not a number,
/// so it cannot pass for one (and `dossier run` refuses the run).
pub fn unfrozen_seed(id: &str) -> String {
    format!("UNFROZEN-{id}")
}

/// minijinja's own globals.
const BUILTIN_GLOBALS: [&str; 4] = ["range", "dict", "debug", "namespace"];

/// What the template functions need to answer, and what they report back.
#[derive(Default)]
pub struct Shared {
    pub splits: BTreeSet<String>,
    pub artifacts: BTreeMap<String, String>,
    /// Runs and their rendered outputs, set once every run's `outs` are rendered.
    pub runs: Option<RunOutputs>,
    pub log: CallLog,
    pub selectors: HashMap<String, Result<Selector, String>>,
    /// The declared preregistrations.
    pub preregs: BTreeSet<String>,
    /// Preregistration → the hash of its freeze entry, for `freeze_seed`.
    pub freezes: BTreeMap<String, String>,
}

/// The runs `out()` can name.
#[derive(Default)]
pub struct RunOutputs {
    pub index: StageIndex,
    /// Per index position: expanded id and outputs.
    pub stages: Vec<(String, BTreeMap<String, String>)>,
    /// Index position → stage number in the campaign.
    pub stage_of: Vec<usize>,
    /// Per index position: its declaration already failed (so errors reading it are not new).
    pub broken: Vec<bool>,
}

/// What one rendering asked for.
#[derive(Default, Debug)]
pub struct CallLog {
    /// Stage numbers whose outputs were read through `out()`.
    pub outs: BTreeSet<usize>,
    /// The paths `out()` returned: they are dependencies of the stage (and enter its key).
    pub paths: Vec<String>,
    pub splits: BTreeSet<String>,
    pub artifacts: BTreeSet<String>,
    /// Preregistrations whose `freeze_seed` was asked for → the freeze entry hash it came from
    /// (`None`: not frozen yet).
    pub freeze_seeds: BTreeMap<String, Option<String>>,
    /// The first structured error a function raised: message, hint, and the text to point at.
    pub error: Option<FnError>,
}

#[derive(Clone, Debug)]
pub struct FnError {
    pub message: String,
    pub hint: Option<String>,
    pub needle: String,
    /// A consequence of a problem already reported.
    pub cascade: bool,
}

/// The campaign's template environment.
pub struct Templates {
    pub env: Environment<'static>,
    pub shared: Arc<Mutex<Shared>>,
}

fn lock(shared: &Mutex<Shared>) -> MutexGuard<'_, Shared> {
    shared.lock().unwrap_or_else(|p| p.into_inner())
}

fn fail(shared: &Mutex<Shared>, message: String, hint: Option<String>, needle: &str) -> Error {
    let mut s = lock(shared);
    if s.log.error.is_none() {
        s.log.error = Some(FnError {
            message: message.clone(),
            hint,
            needle: needle.to_owned(),
            cascade: false,
        });
    }
    Error::new(ErrorKind::InvalidOperation, message)
}

/// The most minijinja steps one manifest field may take to render (a table template gets ten
/// times as many): a loop that never ends is an error naming the field, not a hang.
pub const FUEL: u64 = 5_000_000;

impl Templates {
    pub fn new(shared: Shared) -> Templates {
        let shared = Arc::new(Mutex::new(shared));
        let mut env = Environment::new();
        env.set_undefined_behavior(UndefinedBehavior::Strict);
        // A manifest template renders a path or a command: a loop that never ends is an error
        // naming the field, not a hang.
        env.set_fuel(Some(FUEL));
        env.set_formatter(|out, state, value| {
            if value.kind() == minijinja::value::ValueKind::Seq {
                let mut first = true;
                for item in value.try_iter()? {
                    if !first {
                        out.write_str(" ")?;
                    }
                    first = false;
                    let s = item.to_string();
                    let quoted = shlex::try_quote(&s).map_err(|_| {
                        Error::new(
                            ErrorKind::InvalidOperation,
                            format!("cannot shell-quote `{s}`"),
                        )
                    })?;
                    out.write_str(&quoted)?;
                }
                Ok(())
            } else {
                minijinja::escape_formatter(out, state, value)
            }
        });

        let s = Arc::clone(&shared);
        env.add_function("split", move |name: String| -> Result<Value, Error> {
            let known = lock(&s).splits.contains(&name);
            if !known {
                let hint = did_you_mean(&name, lock(&s).splits.iter().map(String::as_str));
                return Err(fail(&s, format!("unknown split `{name}`"), hint, &name));
            }
            lock(&s).log.splits.insert(name.clone());
            Ok(Value::from(split_path(&name)))
        });

        let s = Arc::clone(&shared);
        env.add_function("artifact", move |id: String| -> Result<Value, Error> {
            let path = lock(&s).artifacts.get(&id).cloned();
            match path {
                Some(p) => {
                    lock(&s).log.artifacts.insert(id);
                    Ok(Value::from(p))
                }
                None => {
                    let hint = did_you_mean(&id, lock(&s).artifacts.keys().map(String::as_str));
                    Err(fail(&s, format!("unknown artifact `{id}`"), hint, &id))
                }
            }
        });

        let s = Arc::clone(&shared);
        env.add_function(
            "freeze_seed",
            move |id: String, salt: Option<String>| -> Result<Value, Error> {
                let (known, hash) = {
                    let g = lock(&s);
                    (g.preregs.contains(&id), g.freezes.get(&id).cloned())
                };
                if !known {
                    let hint = did_you_mean(&id, lock(&s).preregs.iter().map(String::as_str));
                    return Err(fail(
                        &s,
                        format!("`freeze_seed`: unknown preregistration `{id}`"),
                        hint,
                        &id,
                    ));
                }
                lock(&s).log.freeze_seeds.insert(id.clone(), hash.clone());
                Ok(match hash {
                    Some(h) => Value::from(freeze_seed(&h, salt.as_deref().unwrap_or(""))),
                    None => Value::from(unfrozen_seed(&id)),
                })
            },
        );

        let s = Arc::clone(&shared);
        env.add_function(
            "out",
            move |selector: String, name: String| -> Result<Value, Error> {
                out_function(&s, &selector, &name)
            },
        );
        Templates { env, shared }
    }

    /// Clears the call log before a rendering and returns the previous one.
    pub fn take_log(&self) -> CallLog {
        std::mem::take(&mut lock(&self.shared).log)
    }

    pub fn with_shared<R>(&self, f: impl FnOnce(&mut Shared) -> R) -> R {
        f(&mut lock(&self.shared))
    }
}

fn out_function(s: &Mutex<Shared>, selector: &str, name: &str) -> Result<Value, Error> {
    let parsed = {
        let mut g = lock(s);
        g.selectors
            .entry(selector.to_owned())
            .or_insert_with(|| Selector::parse(selector))
            .clone()
    };
    let sel = match parsed {
        Ok(sel) => sel,
        Err(msg) => return Err(fail(s, msg, None, selector)),
    };
    let mut g = lock(s);
    let Some(runs) = g.runs.as_ref() else {
        drop(g);
        return Err(fail(
            s,
            "`out()` cannot be used here: outputs are declared before they are known".to_owned(),
            Some("write the path itself".to_owned()),
            "out(",
        ));
    };
    let hits = match runs.index.select(&sel) {
        Ok(h) => h,
        Err(no) => {
            drop(g);
            // `{{ }}` inside an expression is text, not a variable.
            let hint = match selector.find("{{") {
                Some(i) => {
                    let var = selector[i + 2..]
                        .split("}}")
                        .next()
                        .unwrap_or("")
                        .trim()
                        .to_owned();
                    Some(format!(
                        "`out(...)` is an expression: join the variable to the text, as in `out(\"{}\" ~ {var}, ...)`",
                        &selector[..i]
                    ))
                }
                None => no.hint,
            };
            return Err(fail(
                s,
                format!("selector `{selector}` matches no run"),
                hint,
                selector,
            ));
        }
    };
    if !sel.is_multi() && hits.len() > 1 {
        let n = hits.len();
        let missing: Vec<&String> = runs
            .index
            .vars(hits[0])
            .keys()
            .filter(|k| !sel.keys.iter().any(|(sk, _)| sk == *k))
            .collect();
        let list = match missing.first() {
            Some(k) if selector.contains('@') => format!("{selector},{k}=*"),
            _ => format!("{selector}@*"),
        };
        drop(g);
        return Err(fail(
            s,
            format!("selector `{selector}` matches {n} runs, but without a glob `out()` names one"),
            Some(format!(
                "write `{list}` for the list of all {n}, or name every matrix key"
            )),
            selector,
        ));
    }
    if hits.iter().any(|&h| runs.broken[h]) {
        drop(g);
        let err = fail(
            s,
            format!("selector `{selector}` names a run that failed"),
            None,
            selector,
        );
        if let Some(e) = lock(s).log.error.as_mut() {
            e.cascade = true;
        }
        return Err(err);
    }
    let mut paths = Vec::with_capacity(hits.len());
    for &h in &hits {
        let (id, outs) = &runs.stages[h];
        match outs.get(name) {
            Some(p) => paths.push(p.clone()),
            None => {
                let hint = did_you_mean(name, outs.keys().map(String::as_str)).or_else(|| {
                    Some(format!(
                        "its outputs are {}",
                        crate::base::diagnostic::name_list(outs.keys().map(String::as_str), 8)
                    ))
                });
                let msg = format!("run `{id}` has no output `{name}`");
                drop(g);
                return Err(fail(s, msg, hint, name));
            }
        }
    }
    let stages: Vec<usize> = hits.iter().map(|&h| runs.stage_of[h]).collect();
    g.log.outs.extend(stages);
    g.log.paths.extend(paths.iter().cloned());
    drop(g);
    if sel.is_multi() {
        Ok(Value::from(paths))
    } else {
        Ok(Value::from(paths.swap_remove(0)))
    }
}

/// Which names a template field may use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scope {
    /// `outs` of a run, `out` of a table: no `out()`, `outs` or `deps`.
    Outs,
    /// `deps` of a run: `outs` but not `deps`.
    Deps,
    /// Everything: `cmd`, audit fields.
    Full,
}

/// A variable a template uses that nothing defines: the name (or dotted path) and what is
/// defined there, for the hint.
pub struct Undefined {
    pub path: String,
    pub name: String,
    pub known: Vec<String>,
}

/// Checks the variables a compiled template uses against what its stages will define.
pub fn undefined_variables(
    template: &minijinja::Template<'_, '_>,
    vars: &[&str],
    params: Option<&serde_json::Map<String, serde_json::Value>>,
    outs: &[&str],
    scope: Scope,
) -> Vec<Undefined> {
    let mut top: Vec<String> = vars.iter().map(|v| v.to_string()).collect();
    top.push("params".into());
    if scope != Scope::Outs {
        top.push("outs".into());
        top.extend(["out", "artifact"].map(String::from));
    }
    if scope == Scope::Full {
        top.push("deps".into());
        top.push("freeze_seed".into());
    }
    top.push("split".into());
    top.extend(BUILTIN_GLOBALS.map(String::from));
    let mut found = Vec::new();
    let mut used: Vec<String> = template.undeclared_variables(true).into_iter().collect();
    used.sort();
    for path in used {
        let mut parts = path.split('.');
        let head = parts.next().unwrap_or_default();
        if !top.iter().any(|t| t == head) {
            found.push(Undefined {
                name: head.to_owned(),
                path: head.to_owned(),
                known: top
                    .iter()
                    .filter(|t| !BUILTIN_GLOBALS.contains(&t.as_str()))
                    .cloned()
                    .collect(),
            });
            continue;
        }
        let Some(attr) = parts.next() else { continue };
        let known: Option<Vec<String>> = match head {
            "params" => Some(
                params
                    .map(|p| p.keys().cloned().collect())
                    .unwrap_or_default(),
            ),
            "outs" => Some(outs.iter().map(|o| o.to_string()).collect()),
            _ => None,
        };
        if let Some(known) = known
            && !known.iter().any(|k| k == attr)
        {
            found.push(Undefined {
                path: format!("{head}.{attr}"),
                name: attr.to_owned(),
                known,
            });
        }
    }
    // The same name reported once.
    found.dedup_by(|a, b| a.path == b.path);
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn freeze_seed_is_the_documented_derivation() {
        // python3: d = hashlib.sha256(b"dossier-freeze-seed-v1\0" + H.encode() + b"\0" +
        // salt.encode()).digest(); int.from_bytes(d[:8], "big") >> 1, with H = "ab" * 32.
        let h = "ab".repeat(32);
        assert_eq!(freeze_seed(&h, ""), 8_229_608_448_803_285_837);
        assert_eq!(freeze_seed(&h, "bank"), 6_006_492_574_601_866_083);
        assert!(freeze_seed(&h, "x") < 1 << 63);
    }

    #[test]
    fn freezes_are_read_from_the_first_freeze_entry_of_each_id() {
        let a = r#"{"id":"p","kind":"freeze","seq":1}"#;
        let b = r#"{"id":"p","kind":"amend","seq":2}"#;
        let c = r#"{"id":"q","kind":"freeze","seq":3}"#;
        let f = freezes_of(&format!("{a}\n{b}\n{c}\n"));
        assert_eq!(f.len(), 2);
        assert_eq!(f["p"], crate::base::canonical::sha256_hex(a.as_bytes()));
        assert_eq!(f["q"], crate::base::canonical::sha256_hex(c.as_bytes()));
    }
}
