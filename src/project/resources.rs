//! A run's `resources:`: the checks the validator applies to each value, and the
//! `sbatch` options they become.

use crate::project::campaign::Resources;

/// Why a `resources:` value (or `run --partition`) is refused; the message is what the
/// validator reports after the field's name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ResourceError {
    /// Not a `--mem` size.
    #[error(
        "`{0}` is not a memory size: expected a number of megabytes, or a number with `K`, `M`, `G` or `T` (e.g. `4G`)"
    )]
    Mem(String),
    /// Not a Slurm `--time` limit.
    #[error(
        "`{0}` is not a Slurm time limit: expected `MINUTES`, `MINUTES:SECONDS`, `HOURS:MINUTES:SECONDS`, `DAYS-HOURS`, `DAYS-HOURS:MINUTES`, `DAYS-HOURS:MINUTES:SECONDS` or `UNLIMITED`"
    )]
    Time(String),
    /// A time limit of zero seconds.
    #[error("`{0}` is a time limit of zero")]
    ZeroTime(String),
    /// Not a partition name (or list of them).
    #[error(
        "`{0}` is not a partition name (letters, digits, `_`, `.`, `-`; a list separated by commas)"
    )]
    Partition(String),
    /// A count of zero.
    #[error("must be at least 1 (leave it out to ask for none)")]
    ZeroCount,
    /// An extra `sbatch` argument that is not an option.
    #[error(
        "`{0}` is not an `sbatch` option: each item is one option, e.g. `--constraint=avx2` or `--qos=short`"
    )]
    NotOption(String),
    /// An extra `sbatch` argument that sets `option`, which dossier sets itself.
    #[error(
        "`{arg}`: dossier sets `{option}` itself for every job (it names, follows and records the job by it)"
    )]
    Reserved { arg: String, option: &'static str },
}

/// `sbatch` options dossier sets itself for every job (or that would break how it follows a
/// job); `resources.sbatch` may not give them.
const RESERVED: &[(&str, &str)] = &[
    ("--job-name", "-J"),
    ("--comment", ""),
    ("--output", "-o"),
    ("--error", "-e"),
    ("--chdir", "-D"),
    ("--parsable", ""),
    ("--wrap", ""),
    ("--array", "-a"),
    ("--wait", "-W"),
    ("--test-only", ""),
];

/// Checks `--mem`: digits with an optional `K`, `M`, `G` or `T` (megabytes without).
pub fn check_mem(text: &str) -> Result<(), ResourceError> {
    let digits = text.trim_end_matches(['K', 'M', 'G', 'T', 'k', 'm', 'g', 't']);
    let suffix = text.len() - digits.len();
    if digits.is_empty() || suffix > 1 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return Err(ResourceError::Mem(text.to_owned()));
    }
    Ok(())
}

/// Checks `--time` in one of Slurm's forms: `M`, `M:S`, `H:M:S`, `D-H`, `D-H:M`, `D-H:M:S`,
/// or `UNLIMITED`/`INFINITE`. The result is the limit in seconds (`None`: unlimited).
pub fn check_time(text: &str) -> Result<Option<u64>, ResourceError> {
    let bad = || ResourceError::Time(text.to_owned());
    if matches!(text, "UNLIMITED" | "INFINITE" | "unlimited" | "infinite") {
        return Ok(None);
    }
    let number = |s: &str| -> Result<u64, ResourceError> {
        if s.is_empty() || s.len() > 9 || !s.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad());
        }
        s.parse().map_err(|_| bad())
    };
    let (days, rest) = match text.split_once('-') {
        Some((d, rest)) => (Some(number(d)?), rest),
        None => (None, text),
    };
    let parts: Vec<u64> = rest.split(':').map(number).collect::<Result<_, _>>()?;
    let secs = match (days, parts.as_slice()) {
        (None, [m]) => m * 60,
        (None, [m, s]) => m * 60 + s,
        (None, [h, m, s]) => h * 3600 + m * 60 + s,
        (Some(d), [h]) => d * 86400 + h * 3600,
        (Some(d), [h, m]) => d * 86400 + h * 3600 + m * 60,
        (Some(d), [h, m, s]) => d * 86400 + h * 3600 + m * 60 + s,
        _ => return Err(bad()),
    };
    if secs == 0 {
        return Err(ResourceError::ZeroTime(text.to_owned()));
    }
    Ok(Some(secs))
}

/// Checks a partition name (or a comma-separated list of them).
pub fn check_partition(text: &str) -> Result<(), ResourceError> {
    let ok = !text.is_empty()
        && text.split(',').all(|p| {
            !p.is_empty()
                && p.bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b"_.-".contains(&b))
        });
    if ok {
        Ok(())
    } else {
        Err(ResourceError::Partition(text.to_owned()))
    }
}

/// Checks a count (`cpus`, `gpus`): at least 1.
pub fn check_count(n: u32) -> Result<(), ResourceError> {
    if n == 0 {
        return Err(ResourceError::ZeroCount);
    }
    Ok(())
}

/// Checks one extra `sbatch` argument: an option, and not one dossier sets itself.
pub fn check_sbatch_arg(arg: &str) -> Result<(), ResourceError> {
    if !arg.starts_with('-') || arg == "-" || arg == "--" {
        return Err(ResourceError::NotOption(arg.to_owned()));
    }
    let name = arg.split_once('=').map_or(arg, |(n, _)| n);
    for (long, short) in RESERVED {
        let short_hit = !short.is_empty() && arg.starts_with(short) && !arg.starts_with("--");
        if name == *long || short_hit {
            return Err(ResourceError::Reserved {
                arg: arg.to_owned(),
                option: long,
            });
        }
    }
    Ok(())
}

/// The `sbatch` options of a stage's resources; `default_partition` (`run --partition`) is
/// used when the stage names none.
pub fn sbatch_args(res: Option<&Resources>, default_partition: Option<&str>) -> Vec<String> {
    let mut args = Vec::new();
    let partition = res
        .and_then(|r| r.partition.as_deref())
        .or(default_partition);
    if let Some(p) = partition {
        args.push(format!("--partition={p}"));
    }
    let Some(r) = res else {
        return args;
    };
    if let Some(c) = r.cpus {
        args.push(format!("--cpus-per-task={c}"));
    }
    if let Some(m) = &r.mem {
        args.push(format!("--mem={m}"));
    }
    if let Some(t) = &r.time {
        args.push(format!("--time={t}"));
    }
    if let Some(g) = r.gpus {
        args.push(format!("--gpus={g}"));
    }
    args.extend(r.sbatch.iter().cloned());
    args
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_limits_in_every_slurm_form() {
        assert_eq!(check_time("30"), Ok(Some(1800)));
        assert_eq!(check_time("1:30"), Ok(Some(90)));
        assert_eq!(check_time("2:00:00"), Ok(Some(7200)));
        assert_eq!(check_time("1-0"), Ok(Some(86400)));
        assert_eq!(check_time("1-2:3"), Ok(Some(86400 + 7200 + 180)));
        assert_eq!(check_time("1-2:3:4"), Ok(Some(86400 + 7200 + 184)));
        assert_eq!(check_time("UNLIMITED"), Ok(None));
        for bad in [
            "",
            "1h",
            "1:2:3:4",
            "-1",
            "1-",
            "1-2:3:4:5",
            "0",
            "a:b",
            "1.5",
        ] {
            assert!(check_time(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn memory_sizes() {
        for ok in ["4000", "4G", "512M", "1t", "100K"] {
            assert_eq!(check_mem(ok), Ok(()), "{ok}");
        }
        for bad in ["", "G", "4GB", "4 G", "-1", "1.5G"] {
            assert!(check_mem(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn extra_arguments_may_not_take_over_what_dossier_sets() {
        assert_eq!(check_sbatch_arg("--qos=short"), Ok(()));
        assert_eq!(check_sbatch_arg("--exclusive"), Ok(()));
        assert_eq!(check_sbatch_arg("--export=ALL"), Ok(()));
        for bad in [
            "--job-name=x",
            "-Jx",
            "--output=f",
            "-o",
            "--parsable",
            "--array=1-3",
            "qos",
            "--",
        ] {
            assert!(check_sbatch_arg(bad).is_err(), "{bad}");
        }
        // A long option that merely starts with a reserved short option's letters is fine.
        assert_eq!(check_sbatch_arg("--overcommit"), Ok(()));
    }

    #[test]
    fn messages_name_the_value_and_what_was_expected() {
        let text = |r: Result<(), ResourceError>| r.unwrap_err().to_string();
        assert_eq!(
            text(check_mem("4GB")),
            "`4GB` is not a memory size: expected a number of megabytes, or a number with `K`, `M`, `G` or `T` (e.g. `4G`)"
        );
        assert_eq!(
            text(check_time("0").map(|_| ())),
            "`0` is a time limit of zero"
        );
        assert!(text(check_time("1h").map(|_| ())).starts_with("`1h` is not a Slurm time limit: "));
        assert_eq!(
            text(check_count(0)),
            "must be at least 1 (leave it out to ask for none)"
        );
        assert_eq!(
            text(check_sbatch_arg("-Jx")),
            "`-Jx`: dossier sets `--job-name` itself for every job (it names, follows and records the job by it)"
        );
        assert!(text(check_sbatch_arg("qos")).starts_with("`qos` is not an `sbatch` option: "));
        assert!(text(check_partition("a b")).starts_with("`a b` is not a partition name "));
    }

    #[test]
    fn partitions() {
        assert_eq!(check_partition("gpu"), Ok(()));
        assert_eq!(check_partition("gpu,cpu-long"), Ok(()));
        for bad in ["", "a b", "a,", "x;y"] {
            assert!(check_partition(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_stage_partition_wins_over_the_command_line() {
        let r = Resources {
            cpus: Some(2),
            mem: Some("1G".to_owned()),
            time: Some("5".to_owned()),
            gpus: None,
            partition: Some("gpu".to_owned()),
            sbatch: vec!["--qos=short".to_owned()],
        };
        assert_eq!(
            sbatch_args(Some(&r), Some("debug")),
            [
                "--partition=gpu",
                "--cpus-per-task=2",
                "--mem=1G",
                "--time=5",
                "--qos=short"
            ]
        );
        assert_eq!(sbatch_args(None, Some("debug")), ["--partition=debug"]);
        assert!(sbatch_args(None, None).is_empty());
    }
}
