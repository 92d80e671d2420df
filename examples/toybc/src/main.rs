//! toybc: the example campaign's program — a toy behavior-cloning study of demonstration
//! unlearning, small enough to run a whole campaign on two cores in minutes.
//!
//! Every subcommand is deterministic: the same arguments give the same output bytes. An
//! `--episodes FILE` is a split list as dossier writes it (one episode id per line).

mod measure;
mod model;
mod operators;
mod rng;
mod task;
mod train;

use std::path::Path;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::model::Model;

/// What can go wrong, by cause.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("failed to access `{path}`: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{0}")]
    Format(String),
    #[error("{0}")]
    Usage(String),
    #[error("{0}")]
    Numeric(String),
    #[error("redirect is infeasible: {0}")]
    Infeasible(String),
}

impl Error {
    pub fn io(path: &str, source: std::io::Error) -> Error {
        Error::Io {
            path: path.to_owned(),
            source,
        }
    }
}

/// Writes a file, creating its directory.
pub fn write_file(path: &str, bytes: &[u8]) -> Result<(), Error> {
    if let Some(dir) = Path::new(path)
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
    {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(&dir.display().to_string(), e))?;
    }
    std::fs::write(path, bytes).map_err(|e| Error::io(path, e))
}

/// Reads a split list: one episode id per line, blank lines ignored.
fn episodes(path: &str) -> Result<Vec<u64>, Error> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            l.trim().parse().map_err(|_| {
                Error::Format(format!(
                    "`{path}`:{}: expected an episode id, found `{}`",
                    i + 1,
                    l.trim()
                ))
            })
        })
        .collect()
}

#[derive(Parser)]
#[command(
    name = "toybc",
    version,
    about = "A toy behavior-cloning study of demonstration unlearning"
)]
struct Args {
    /// A seed drawn from the preregistration's freeze (dossier's `freeze_seed`): mixed into
    /// every seeded draw (`train`, `bank`, `rollout`), so that the results could not have been
    /// computed before the freeze. The other commands are deterministic functions of models
    /// trained with it and only carry it.
    #[arg(long, global = true, value_name = "N")]
    freeze_seed: Option<u64>,
    #[command(subcommand)]
    command: Command,
}

/// A draw's seed with the freeze seed mixed in: `seed + freeze_seed × 0x9E3779B97F4A7C15`
/// (mod 2^64; the golden-ratio increment of SplitMix64), `seed` itself without one.
fn mixed(seed: u64, freeze_seed: Option<u64>) -> u64 {
    match freeze_seed {
        Some(f) => seed.wrapping_add(f.wrapping_mul(0x9E37_79B9_7F4A_7C15)),
        None => seed,
    }
}

#[derive(Subcommand)]
enum Command {
    /// Train a policy from scratch on the listed episodes.
    Train {
        #[arg(long)]
        episodes: String,
        #[arg(long)]
        seed: u64,
        /// Minibatches of the training stream.
        #[arg(long, default_value_t = 2000)]
        steps: usize,
        #[arg(long)]
        out: String,
    },
    /// Fine-tune on the listed (retain) episodes: `budget` gradient steps.
    Finetune {
        #[arg(long)]
        model: String,
        #[arg(long)]
        episodes: String,
        /// Step size relative to the gradient's Lipschitz constant (below 2 is stable).
        #[arg(long, default_value_t = 0.5)]
        lr: f64,
        #[arg(long)]
        budget: usize,
        #[arg(long)]
        out: String,
    },
    /// Gradient ascent on the listed (forget) episodes, with a retain-loss guard.
    Ascent {
        #[arg(long)]
        model: String,
        #[arg(long)]
        episodes: String,
        /// Step size relative to the forget loss's Lipschitz constant.
        #[arg(long, default_value_t = operators::ASCENT_LR)]
        lr: f64,
        #[arg(long)]
        budget: usize,
        #[arg(long)]
        out: String,
    },
    /// Redirect the listed (forget) episodes' BRANCH states to retrieved clean actions.
    Redirect {
        #[arg(long)]
        model: String,
        #[arg(long)]
        episodes: String,
        #[arg(long)]
        budget: usize,
        #[arg(long)]
        out: String,
    },
    /// Per-frame losses of members (`--episodes`) and non-members (`--holdout`), as CSV.
    Losses {
        #[arg(long)]
        model: String,
        #[arg(long)]
        episodes: String,
        #[arg(long)]
        holdout: String,
        #[arg(long)]
        out: String,
    },
    /// An action bank at the matched states (.npy) and its region labels (JSON).
    Bank {
        #[arg(long)]
        model: String,
        #[arg(long, default_value_t = 4)]
        samples: usize,
        #[arg(long)]
        seed: u64,
        #[arg(long)]
        out: String,
        #[arg(long)]
        regions: String,
    },
    /// Closed-loop trials from the seed's fixed sequence of initial positions, as CSV.
    Rollout {
        #[arg(long)]
        model: String,
        #[arg(long, default_value_t = 20)]
        trials: usize,
        #[arg(long)]
        seed: u64,
        #[arg(long)]
        out: String,
        /// Also write the failed trials' modes alone (`trial,mode`).
        #[arg(long)]
        failures: Option<String>,
    },
    /// Shuffle the trials of several conditions into one blind scoring sheet
    /// (`blind,success,mode`) and write the blind id → (condition, trial) map apart.
    Blind {
        /// Trial CSVs, one per condition.
        #[arg(long, num_args = 1.., required = true)]
        trials: Vec<String>,
        /// The conditions' names, in the order of `--trials`.
        #[arg(long, num_args = 1.., required = true)]
        conditions: Vec<String>,
        /// The shuffle's seed; drawn from the operating system when left out, so that the
        /// map is a secret.
        #[arg(long)]
        seed: Option<u64>,
        #[arg(long)]
        out: String,
        #[arg(long)]
        map: String,
    },
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(args.command, args.freeze_seed) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(command: Command, freeze_seed: Option<u64>) -> Result<(), Error> {
    match command {
        Command::Train {
            episodes: list,
            seed,
            steps,
            out,
        } => train::train(&episodes(&list)?, mixed(seed, freeze_seed), steps)?.write(&out),
        Command::Finetune {
            model,
            episodes: list,
            lr,
            budget,
            out,
        } => operators::finetune(Model::read(&model)?, &episodes(&list)?, lr, budget)?.write(&out),
        Command::Ascent {
            model,
            episodes: list,
            lr,
            budget,
            out,
        } => operators::ascent(Model::read(&model)?, &episodes(&list)?, lr, budget)?.write(&out),
        Command::Redirect {
            model,
            episodes: list,
            budget,
            out,
        } => operators::redirect(Model::read(&model)?, &episodes(&list)?, budget)?.write(&out),
        Command::Losses {
            model,
            episodes: list,
            holdout,
            out,
        } => {
            let m = Model::read(&model)?;
            let csv = measure::losses(&m, &episodes(&list)?, &episodes(&holdout)?);
            write_file(&out, csv.as_bytes())
        }
        Command::Bank {
            model,
            samples,
            seed,
            out,
            regions,
        } => {
            let m = Model::read(&model)?;
            let (values, shape, labels) = measure::bank(&m, samples, mixed(seed, freeze_seed));
            write_file(&out, &measure::npy(&values, &shape))?;
            let json = serde_json::to_vec(&labels).map_err(|e| Error::Format(e.to_string()))?;
            write_file(&regions, &json)
        }
        Command::Rollout {
            model,
            trials,
            seed,
            out,
            failures,
        } => {
            let m = Model::read(&model)?;
            let results = measure::rollout(&m, trials, mixed(seed, freeze_seed));
            write_file(&out, measure::trials_csv(&results).as_bytes())?;
            match failures {
                Some(f) => write_file(&f, measure::failures_csv(&results).as_bytes()),
                None => Ok(()),
            }
        }
        Command::Blind {
            trials,
            conditions,
            seed,
            out,
            map,
        } => blind(&trials, &conditions, seed, &out, &map),
    }
}

fn blind(
    trials: &[String],
    conditions: &[String],
    seed: Option<u64>,
    out: &str,
    map: &str,
) -> Result<(), Error> {
    if trials.len() != conditions.len() {
        return Err(Error::Usage(format!(
            "{} trial files but {} conditions",
            trials.len(),
            conditions.len()
        )));
    }
    let mut rows = Vec::new();
    for (path, condition) in trials.iter().zip(conditions) {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        for line in text.lines().skip(1).filter(|l| !l.is_empty()) {
            let cells: Vec<&str> = line.split(',').collect();
            let [trial, success, mode] = cells[..] else {
                return Err(Error::Format(format!(
                    "`{path}`: expected `trial,success,mode`, found `{line}`"
                )));
            };
            rows.push((
                condition.clone(),
                trial.to_owned(),
                success.to_owned(),
                mode.to_owned(),
            ));
        }
    }
    let seed = match seed {
        Some(s) => s,
        None => {
            let mut bytes = [0u8; 8];
            let mut f =
                std::fs::File::open("/dev/urandom").map_err(|e| Error::io("/dev/urandom", e))?;
            std::io::Read::read_exact(&mut f, &mut bytes)
                .map_err(|e| Error::io("/dev/urandom", e))?;
            u64::from_le_bytes(bytes)
        }
    };
    // Fisher–Yates with the blind stream.
    let mut d = rng::Draws::new(seed, rng::stream::BLIND, 0);
    for i in (1..rows.len()).rev() {
        let j = d.below(i as u64 + 1) as usize;
        rows.swap(i, j);
    }
    let mut sheet = String::from("blind,success,mode\n");
    let mut mapping = serde_json::Map::new();
    for (k, (condition, trial, success, mode)) in rows.iter().enumerate() {
        sheet.push_str(&format!("{k},{success},{mode}\n"));
        mapping.insert(
            k.to_string(),
            serde_json::json!({"condition": condition, "trial": trial}),
        );
    }
    write_file(out, sheet.as_bytes())?;
    let json = serde_json::to_vec_pretty(&mapping).map_err(|e| Error::Format(e.to_string()))?;
    write_file(map, &json)
}
