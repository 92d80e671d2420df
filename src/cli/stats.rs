//! `dossier stats KIND ...`: one audit statistic on inline numbers, so that a
//! reviewer can recompute a published number by hand.
//!
//! Raw arguments (clap) are resolved into numbers first — a list is comma- or
//! whitespace-separated numbers or a JSON array, inline or in a file named `@PATH` (a `.npy`
//! array or a scores artifact `.json`/`.csv` works too) — and then handed to the pure
//! functions of [`crate::stats`]. `--json` prints the result struct as serde
//! serializes it; without it, one human-readable line. Exit codes: 2 when the command line is
//! wrong (a bad number, an impossible parameter, a missing `@file`), 1 when a file it names is
//! malformed, 0 otherwise.

use std::path::{Path, PathBuf};

use clap::Subcommand;
use serde::Serialize;

use crate::audit::inputs as artifact;
use crate::base::exit_code;
use crate::stats;

/// The arguments of `dossier stats`.
#[derive(clap::Args, Debug)]
pub struct StatsArgs {
    #[command(subcommand)]
    kind: StatsKind,
    /// Print the result as JSON.
    #[arg(long, global = true)]
    json: bool,
}

/// The statistics `dossier stats` computes, each with its inputs.
#[derive(Subcommand, Debug)]
pub enum StatsKind {
    /// The Wilson score interval of a success rate.
    Wilson {
        #[arg(long, value_name = "K")]
        successes: u64,
        #[arg(long, value_name = "N")]
        trials: u64,
        #[arg(long, value_name = "L", default_value_t = 0.95)]
        level: f64,
    },
    /// The exact McNemar test on paired 0/1 outcomes, or on the discordant counts.
    Mcnemar {
        /// 0/1 per trial for the condition.
        #[arg(long, value_name = "LIST", allow_hyphen_values = true, requires = "reference", conflicts_with_all = ["b", "c"])]
        condition: Option<String>,
        /// 0/1 per trial for the reference, paired by position.
        #[arg(
            long,
            value_name = "LIST",
            allow_hyphen_values = true,
            requires = "condition"
        )]
        reference: Option<String>,
        /// Pairs where the reference succeeded and the condition failed.
        #[arg(long, value_name = "B", requires = "c")]
        b: Option<u64>,
        /// Pairs where the condition succeeded and the reference failed.
        #[arg(long, value_name = "C", requires = "b")]
        c: Option<u64>,
    },
    /// Welch's two-sided t test of equal means.
    Welch {
        #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
        a: String,
        #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
        b: String,
    },
    /// Stouffer's combination of one-sided p-values.
    Stouffer {
        #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
        p: String,
    },
    /// The agreement of two label vectors: the rate with its Wilson CI, and Cohen's kappa.
    Agreement {
        /// One label per item (strings or integers).
        #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
        a: String,
        /// One label per item, paired with `--a` by position.
        #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
        b: String,
        /// The Wilson interval's level.
        #[arg(long, value_name = "L", default_value_t = 0.95)]
        level: f64,
    },
    /// Spearman's rank correlation, two-sided p by the t approximation or a permutation test.
    Spearman {
        /// The first numbers.
        #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
        x: String,
        /// Paired with `--x` by position.
        #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
        y: String,
        /// A permutation test of N permutations: exact when n! <= N, else drawn (needs --seed).
        #[arg(long, value_name = "N")]
        permutations: Option<usize>,
        /// The seed of the drawn permutations (needs --permutations).
        #[arg(long, value_name = "S", requires = "permutations")]
        seed: Option<u64>,
    },
    /// The rank AUC of members against non-members, with a stratified bootstrap CI.
    Auc {
        #[command(flatten)]
        scores: Scores,
        /// Bootstrap resamples (needs --seed).
        #[arg(long, value_name = "R", requires = "seed")]
        bootstrap: Option<usize>,
        #[arg(long, value_name = "S", requires = "bootstrap")]
        seed: Option<u64>,
        /// The interval's level (default 0.95).
        #[arg(long, value_name = "L", requires = "bootstrap")]
        level: Option<f64>,
    },
    /// The label-permutation test of the AUC.
    Permutation {
        #[command(flatten)]
        scores: Scores,
        #[arg(long, value_name = "N")]
        permutations: usize,
        #[arg(long, value_name = "S")]
        seed: u64,
    },
    /// The joint retrain-consistency (conformal) test of one candidate.
    Conformal {
        /// `@FILE`: a JSON array of K coordinate vectors (or the array inline).
        #[arg(long, value_name = "@FILE")]
        replicas: String,
        #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
        candidate: String,
        #[arg(long, value_name = "A", default_value_t = stats::conformal::DEFAULT_ALPHA)]
        alpha: f64,
    },
    /// n, mean, SD, min, max and median of a list.
    Summary {
        #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
        values: String,
    },
    /// The 5th, 25th, 50th, 75th and 95th percentiles of a list (numpy's linear interpolation).
    Quantiles {
        #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
        values: String,
        /// More levels, each in [0, 1], e.g. `0.1,0.9`.
        #[arg(long, value_name = "LIST", value_delimiter = ',')]
        levels: Vec<f64>,
    },
    /// Precision at k of a ranking of scores against known positives, with the range that
    /// ties at the cut allow.
    Precision {
        /// One score per item.
        #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
        scores: String,
        /// The 0-based indices of the true positives.
        #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
        positives: String,
        /// How many items are flagged.
        #[arg(long, value_name = "K")]
        k: usize,
        /// Lower scores are flagged first; by default higher ones are.
        #[arg(long)]
        lower_is_positive: bool,
    },
    /// The step at which the mean paired difference a − b crosses a threshold, with a paired
    /// bootstrap CI.
    Crossing {
        /// `@FILE`: a JSON array of per-observation arrays, one value per step (or the array
        /// inline, or a 2-D `.npy`).
        #[arg(long, value_name = "@FILE")]
        a: String,
        /// The same observations at the same steps, paired with `--a`.
        #[arg(long, value_name = "@FILE")]
        b: String,
        /// The x-coordinate of each step, increasing (default 0, 1, 2, ...).
        #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
        steps: Option<String>,
        /// The level crossed.
        #[arg(
            long,
            value_name = "X",
            default_value_t = 0.0,
            allow_hyphen_values = true
        )]
        threshold: f64,
        /// Paired bootstrap resamples of the observations (needs --seed).
        #[arg(long, value_name = "R", requires = "seed")]
        bootstrap: Option<usize>,
        /// The seed of the bootstrap's resamples (needs --bootstrap).
        #[arg(long, value_name = "S", requires = "bootstrap")]
        seed: Option<u64>,
        /// The interval's level (default 0.95).
        #[arg(long, value_name = "L", requires = "bootstrap")]
        level: Option<f64>,
    },
}

/// Member and non-member scores and their orientation.
#[derive(clap::Args, Debug)]
pub struct Scores {
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    members: String,
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    nonmembers: String,
    /// A lower score is more member-like (losses); by default a higher one is.
    #[arg(long)]
    lower_is_member: bool,
}

/// Why a stats command failed, and so its exit code.
enum Failure {
    /// The command line is wrong (a bad number, an impossible parameter, a missing file).
    Usage(String),
    /// A file named on the command line is malformed.
    Problem(String),
}

impl From<stats::StatsError> for Failure {
    fn from(e: stats::StatsError) -> Failure {
        Failure::Usage(e.to_string())
    }
}

/// Where `@PATH` arguments are resolved: `-C DIR` if given, else the current directory.
struct Inputs {
    base: PathBuf,
}

impl Inputs {
    /// The bytes of `@PATH`.
    fn file(&self, option: &str, path: &str) -> Result<Vec<u8>, Failure> {
        std::fs::read(self.base.join(path))
            .map_err(|e| Failure::Usage(format!("`--{option}`: cannot read `{path}`: {e}")))
    }

    fn utf8(path: &str, bytes: Vec<u8>) -> Result<String, Failure> {
        String::from_utf8(bytes)
            .map_err(|_| Failure::Problem(format!("`{path}`: expected UTF-8 text")))
    }

    /// A list of numbers: inline, or `@PATH` to a text file of numbers or a JSON array; a
    /// `.npy` array (flattened in C order); or a scores artifact (`.json` object or `.csv`),
    /// one number per episode in episode order, per-frame losses averaged per episode.
    fn numbers(&self, option: &str, raw: &str) -> Result<Vec<f64>, Failure> {
        let Some(path) = raw.strip_prefix('@') else {
            return artifact::parse_numbers(&format!("--{option}"), raw)
                .map_err(|e| Failure::Usage(e.to_string()));
        };
        let bytes = self.file(option, path)?;
        let problem = |e: artifact::ArtifactError| Failure::Problem(e.to_string());
        let extension = extension(path);
        let scores = |format| -> Result<Vec<f64>, Failure> {
            let losses = artifact::parse_losses(path, format, &bytes).map_err(problem)?;
            Ok(losses.per_episode().into_values().collect())
        };
        match extension.as_deref() {
            Some("npy") => Ok(artifact::parse_npy(path, &bytes).map_err(problem)?.data),
            Some("csv") => scores(artifact::Format::Csv),
            Some("json") if bytes.trim_ascii_start().starts_with(b"{") => {
                scores(artifact::Format::Json)
            }
            _ => {
                artifact::parse_numbers(path, &Inputs::utf8(path, bytes.clone())?).map_err(problem)
            }
        }
    }

    /// A list of labels: inline, or `@PATH` to a text file of labels or a JSON array of
    /// strings and integers; a CSV with a header (its last column); or an integer `.npy` array.
    fn labels(&self, option: &str, raw: &str) -> Result<Vec<String>, Failure> {
        let Some(path) = raw.strip_prefix('@') else {
            return artifact::parse_labels(&format!("--{option}"), raw)
                .map_err(|e| Failure::Usage(e.to_string()));
        };
        let bytes = self.file(option, path)?;
        let problem = |e: artifact::ArtifactError| Failure::Problem(e.to_string());
        let extension = extension(path);
        match extension.as_deref() {
            Some("npy") => artifact::parse_label_npy(path, &bytes).map_err(problem),
            Some("csv") => artifact::parse_label_column(path, &bytes, None).map_err(problem),
            _ => artifact::parse_labels(path, &Inputs::utf8(path, bytes)?).map_err(problem),
        }
    }

    /// A matrix: a JSON array of arrays, inline or `@PATH`, or `@PATH` to a 2-D `.npy`.
    fn matrix(&self, option: &str, raw: &str) -> Result<Vec<Vec<f64>>, Failure> {
        if let Some(path) = raw.strip_prefix('@')
            && extension(path).as_deref() == Some("npy")
        {
            let bytes = self.file(option, path)?;
            let array =
                artifact::parse_npy(path, &bytes).map_err(|e| Failure::Problem(e.to_string()))?;
            return match array.shape[..] {
                [_, cols] if cols > 0 => Ok(array.data.chunks(cols).map(<[f64]>::to_vec).collect()),
                [rows, 0] => Ok(vec![Vec::new(); rows]),
                _ => Err(Failure::Problem(format!(
                    "`{path}`: expected a 2-D array [observations, steps], found shape {:?}",
                    array.shape
                ))),
            };
        }
        match raw.strip_prefix('@') {
            Some(path) => {
                let text = Inputs::utf8(path, self.file(option, path)?)?;
                artifact::parse_matrix(path, &text).map_err(|e| Failure::Problem(e.to_string()))
            }
            None => artifact::parse_matrix(&format!("--{option}"), raw)
                .map_err(|e| Failure::Usage(e.to_string())),
        }
    }

    /// A JSON array of vectors, inline or `@PATH`.
    fn vectors(&self, option: &str, raw: &str) -> Result<Vec<Vec<f64>>, Failure> {
        match raw.strip_prefix('@') {
            Some(path) => {
                let text = Inputs::utf8(path, self.file(option, path)?)?;
                artifact::parse_vectors(path, &text).map_err(|e| Failure::Problem(e.to_string()))
            }
            None => artifact::parse_vectors(&format!("--{option}"), raw)
                .map_err(|e| Failure::Usage(e.to_string())),
        }
    }
}

/// Runs one stats command; `base` resolves `@PATH` arguments. Returns the exit code.
pub(super) fn run(args: StatsArgs, base: &Path) -> i32 {
    let inputs = Inputs {
        base: base.to_path_buf(),
    };
    match compute(args.kind, &inputs) {
        Ok(result) => {
            let text = if args.json {
                result.json()
            } else {
                result.human()
            };
            println!("{text}");
            exit_code::OK
        }
        Err(Failure::Usage(m)) => {
            eprintln!("error: {m}");
            exit_code::USAGE
        }
        Err(Failure::Problem(m)) => {
            eprintln!("error: {m}");
            exit_code::PROBLEMS
        }
    }
}

/// One computed result.
enum Output {
    Wilson(stats::Wilson),
    McNemar(stats::McNemar),
    Welch(stats::Welch),
    Stouffer(stats::Stouffer),
    Auc(stats::Auc),
    Permutation(stats::Permutation),
    Agreement(stats::Agreement),
    Spearman(stats::Spearman),
    Conformal(stats::Conformal),
    Summary(stats::Summary),
    Quantiles(stats::Quantiles),
    Precision(stats::Precision),
    Crossing(stats::Crossing),
}

fn compute(kind: StatsKind, inputs: &Inputs) -> Result<Output, Failure> {
    Ok(match kind {
        StatsKind::Wilson {
            successes,
            trials,
            level,
        } => Output::Wilson(stats::wilson(successes, trials, level)?),
        StatsKind::Mcnemar {
            condition,
            reference,
            b,
            c,
        } => match (condition, reference, b, c) {
            (Some(cond), Some(refr), None, None) => {
                let cond = inputs.numbers("condition", &cond)?;
                let refr = inputs.numbers("reference", &refr)?;
                Output::McNemar(stats::mcnemar(&cond, &refr)?)
            }
            (None, None, Some(b), Some(c)) => Output::McNemar(stats::mcnemar_counts(b, c)?),
            _ => {
                return Err(Failure::Usage(
                    "mcnemar takes `--condition LIST --reference LIST` or `--b B --c C`".into(),
                ));
            }
        },
        StatsKind::Welch { a, b } => {
            let a = inputs.numbers("a", &a)?;
            let b = inputs.numbers("b", &b)?;
            Output::Welch(stats::welch(&a, &b)?)
        }
        StatsKind::Stouffer { p } => Output::Stouffer(stats::stouffer(&inputs.numbers("p", &p)?)?),
        StatsKind::Auc {
            scores,
            bootstrap,
            seed,
            level,
        } => {
            let (m, n) = scores.read(inputs)?;
            let boot = match (bootstrap, seed) {
                (Some(resamples), Some(seed)) => Some(stats::Bootstrap {
                    resamples,
                    seed,
                    level: level.unwrap_or(0.95),
                }),
                _ => None,
            };
            Output::Auc(stats::auc(&m, &n, scores.lower_is_member, boot)?)
        }
        StatsKind::Permutation {
            scores,
            permutations,
            seed,
        } => {
            let (m, n) = scores.read(inputs)?;
            Output::Permutation(stats::permutation(
                &m,
                &n,
                scores.lower_is_member,
                permutations,
                seed,
            )?)
        }
        StatsKind::Agreement { a, b, level } => {
            let a = inputs.labels("a", &a)?;
            let b = inputs.labels("b", &b)?;
            Output::Agreement(stats::agreement(&a, &b, level)?)
        }
        StatsKind::Spearman {
            x,
            y,
            permutations,
            seed,
        } => {
            let x = inputs.numbers("x", &x)?;
            let y = inputs.numbers("y", &y)?;
            Output::Spearman(stats::spearman(&x, &y, permutations, seed)?)
        }
        StatsKind::Conformal {
            replicas,
            candidate,
            alpha,
        } => {
            let replicas = inputs.vectors("replicas", &replicas)?;
            let candidate = inputs.numbers("candidate", &candidate)?;
            Output::Conformal(stats::conformal(&replicas, &candidate, alpha)?)
        }
        StatsKind::Summary { values } => {
            Output::Summary(stats::summary(&inputs.numbers("values", &values)?)?)
        }
        StatsKind::Quantiles { values, levels } => Output::Quantiles(stats::quantiles(
            &inputs.numbers("values", &values)?,
            &levels,
        )?),
        StatsKind::Precision {
            scores,
            positives,
            k,
            lower_is_positive,
        } => {
            let scores = inputs.numbers("scores", &scores)?;
            let positives =
                stats::precision::indices("positives", &inputs.numbers("positives", &positives)?)?;
            Output::Precision(stats::precision(&scores, &positives, k, lower_is_positive)?)
        }
        StatsKind::Crossing {
            a,
            b,
            steps,
            threshold,
            bootstrap,
            seed,
            level,
        } => {
            let a = inputs.matrix("a", &a)?;
            let b = inputs.matrix("b", &b)?;
            let steps = steps.map(|s| inputs.numbers("steps", &s)).transpose()?;
            let boot = match (bootstrap, seed) {
                (Some(resamples), Some(seed)) => Some(stats::Bootstrap {
                    resamples,
                    seed,
                    level: level.unwrap_or(0.95),
                }),
                _ => None,
            };
            Output::Crossing(stats::crossing(&a, &b, steps.as_deref(), threshold, boot)?)
        }
    })
}

impl Scores {
    fn read(&self, inputs: &Inputs) -> Result<(Vec<f64>, Vec<f64>), Failure> {
        Ok((
            inputs.numbers("members", &self.members)?,
            inputs.numbers("nonmembers", &self.nonmembers)?,
        ))
    }
}

fn to_json<T: Serialize>(value: &T) -> String {
    // The result structs hold numbers, strings and options only, which always serialize.
    serde_json::to_string_pretty(value).unwrap_or_default()
}

/// A number for a human: four significant digits, no exponent for ordinary magnitudes.
fn g(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let digits = (3 - x.abs().log10().floor() as i32).clamp(0, 12) as usize;
    let s = format!("{x:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn pct(level: f64) -> String {
    g(level * 100.0)
}

impl Output {
    fn json(&self) -> String {
        match self {
            Output::Wilson(r) => to_json(r),
            Output::McNemar(r) => to_json(r),
            Output::Welch(r) => to_json(r),
            Output::Stouffer(r) => to_json(r),
            Output::Auc(r) => to_json(r),
            Output::Permutation(r) => to_json(r),
            Output::Agreement(r) => to_json(r),
            Output::Spearman(r) => to_json(r),
            Output::Conformal(r) => to_json(r),
            Output::Summary(r) => to_json(r),
            Output::Quantiles(r) => to_json(r),
            Output::Precision(r) => to_json(r),
            Output::Crossing(r) => to_json(r),
        }
    }

    fn human(&self) -> String {
        match self {
            Output::Wilson(r) => format!(
                "{}/{} = {}, {}% Wilson CI [{}, {}]",
                r.successes,
                r.trials,
                g(r.estimate),
                pct(r.level),
                g(r.lo),
                g(r.hi)
            ),
            Output::McNemar(r) => {
                format!("b = {}, c = {}, exact McNemar p = {}", r.b, r.c, g(r.p))
            }
            Output::Welch(r) => format!(
                "mean {} (sd {}, n {}) vs {} (sd {}, n {}): Welch t = {}, df = {}, p = {}",
                g(r.mean_a),
                g(r.sd_a),
                r.n_a,
                g(r.mean_b),
                g(r.sd_b),
                r.n_b,
                g(r.t),
                g(r.df),
                g(r.p)
            ),
            Output::Stouffer(r) => format!(
                "Stouffer Z = {} over {} p-values, one-sided p = {}",
                g(r.z),
                r.k,
                g(r.p)
            ),
            Output::Auc(r) => {
                let mut s = format!(
                    "AUC = {} ({} members, {} non-members)",
                    g(r.auc),
                    r.n_members,
                    r.n_nonmembers
                );
                if let (Some(lo), Some(hi), Some(level), Some(resamples), Some(seed)) =
                    (r.lo, r.hi, r.level, r.resamples, r.seed)
                {
                    s.push_str(&format!(
                        ", {}% bootstrap CI [{}, {}] ({resamples} resamples, seed {seed})",
                        pct(level),
                        g(lo),
                        g(hi)
                    ));
                }
                s
            }
            Output::Permutation(r) => format!(
                "AUC = {}, permutation p = {} ({} permutations, seed {}); {}% permutation band [{}, {}]",
                g(r.auc),
                g(r.p),
                r.permutations,
                r.seed,
                pct(r.band_level),
                g(r.band_lo),
                g(r.band_hi)
            ),
            Output::Agreement(r) => {
                let kappa = match (r.kappa, r.kappa_se) {
                    (Some(k), Some(se)) => format!("Cohen's kappa = {} (SE {})", g(k), g(se)),
                    _ => format!(
                        "Cohen's kappa undefined: {}",
                        r.kappa_reason.as_deref().unwrap_or("no reason recorded")
                    ),
                };
                format!(
                    "{}/{} agree = {}, {}% Wilson CI [{}, {}]; {kappa}; {} {}",
                    r.agree,
                    r.n,
                    g(r.rate),
                    pct(r.level),
                    g(r.lo),
                    g(r.hi),
                    r.categories,
                    if r.categories == 1 {
                        "category"
                    } else {
                        "categories"
                    }
                )
            }
            Output::Spearman(r) => match (r.rho, r.p) {
                (Some(rho), Some(p)) => {
                    let how = match (r.exact, r.permutations, r.seed) {
                        (Some(true), Some(n), _) => {
                            format!("exact permutation p = {} ({n} permutations)", g(p))
                        }
                        (Some(false), Some(n), Some(seed)) => {
                            format!("permutation p = {} ({n} permutations, seed {seed})", g(p))
                        }
                        _ => format!("t-approximation p = {}", g(p)),
                    };
                    format!("Spearman rho = {} (n = {}), two-sided {how}", g(rho), r.n)
                }
                _ => format!(
                    "Spearman rho undefined (n = {}): {}",
                    r.n,
                    r.reason.as_deref().unwrap_or("no reason recorded")
                ),
            },
            Output::Conformal(r) => match (r.score, r.p, r.reject, &r.replica_scores) {
                (Some(score), Some(p), Some(reject), Some(scores)) => {
                    let lo = scores.iter().copied().fold(f64::INFINITY, f64::min);
                    let hi = scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    format!(
                        "nonconformity {} against replicas {}–{} (K = {}): p = {}, {} at alpha = {}",
                        g(score),
                        g(lo),
                        g(hi),
                        r.k,
                        g(p),
                        if reject { "rejected" } else { "not rejected" },
                        g(r.alpha)
                    )
                }
                _ => format!(
                    "undefined (K = {}): {}",
                    r.k,
                    r.reason.as_deref().unwrap_or("no reason recorded")
                ),
            },
            Output::Summary(r) => format!(
                "n = {}, mean {}, sd {}, min {}, median {}, max {}",
                r.n,
                g(r.mean),
                r.sd.map_or_else(|| "undefined".to_string(), g),
                g(r.min),
                g(r.median),
                g(r.max)
            ),
            Output::Quantiles(r) => {
                let mut text = format!(
                    "n = {}, q05 {}, q25 {}, q50 {}, q75 {}, q95 {}",
                    r.n,
                    g(r.q05),
                    g(r.q25),
                    g(r.q50),
                    g(r.q75),
                    g(r.q95)
                );
                for q in &r.at {
                    text.push_str(&format!(", q({}) {}", g(q.level), g(q.value)));
                }
                text
            }
            Output::Precision(r) => human_precision(r),
            Output::Crossing(r) => human_crossing(r),
        }
    }
}

/// `P@k = …`, and the range over tie-breaks when ties straddle the cut.
fn human_precision(r: &stats::Precision) -> String {
    let mut s = format!(
        "P@{} = {} ({} of {} flagged are positives; {} scores, {} {})",
        r.k,
        g(r.precision),
        r.hits,
        r.k,
        r.n,
        r.n_positives,
        if r.n_positives == 1 {
            "positive"
        } else {
            "positives"
        }
    );
    if r.tied > 0 {
        s.push_str(&format!(
            "; {} scores tie at the cut: {} to {} over tie-breaks",
            r.tied,
            g(r.precision_min),
            g(r.precision_max)
        ));
    }
    s
}

/// The crossing step (or why there is none), and the bootstrap's interval and counts.
fn human_crossing(r: &stats::Crossing) -> String {
    let mut s = match (r.step, r.between) {
        (Some(step), Some([x0, x1])) => format!(
            "mean a − b crosses {} at step {} (between {} and {}; {} observations)",
            g(r.threshold),
            g(step),
            g(x0),
            g(x1),
            r.n
        ),
        _ => format!(
            "mean a − b: no crossing of {}, it {} ({} observations)",
            g(r.threshold),
            r.reason.as_deref().unwrap_or("does not cross"),
            r.n
        ),
    };
    if let (Some(resamples), Some(seed), Some(crossed), Some(never), Some(level)) =
        (r.bootstrap, r.seed, r.crossed, r.never, r.level)
    {
        match (r.lo, r.hi) {
            (Some(lo), Some(hi)) => s.push_str(&format!(
                ", {}% paired bootstrap CI [{}, {}] over the {crossed} of {resamples} resamples that cross ({}% never do; seed {seed})",
                pct(level),
                g(lo),
                g(hi),
                pct(never)
            )),
            _ => s.push_str(&format!(
                ", no resample of {resamples} crosses (seed {seed})"
            )),
        }
    }
    s
}

/// The extension of a `@PATH`, lower-cased: what says how the file is read.
fn extension(path: &str) -> Option<String> {
    Path::new(path)
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
}

#[cfg(test)]
mod tests {
    use super::g;

    #[test]
    fn human_numbers_have_four_significant_digits() {
        assert_eq!(g(0.017471415095697756), "0.01747");
        assert_eq!(g(3.7845467904776506), "3.785");
        assert_eq!(g(72.64), "72.64");
        assert_eq!(g(0.5), "0.5");
        assert_eq!(g(12345.6), "12346");
        assert_eq!(g(1.0), "1");
        assert_eq!(g(0.0), "0");
    }
}
