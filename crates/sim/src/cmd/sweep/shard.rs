//! `--shard K/N` and `--shard auto`: which shard of the run list this process runs.
//!
//! `auto` takes the shard from the cluster's scheduler: a Slurm job array task has
//! `SLURM_ARRAY_TASK_ID` (K) and `SLURM_ARRAY_TASK_COUNT` (N; `--shard-count` replaces it when
//! only some tasks of the array are submitted again); a Kubernetes Indexed Job pod has
//! `JOB_COMPLETION_INDEX` (K) and takes N from `--shard-count`. K must lie in `0..N`, so a Slurm
//! array is `--array=0-(N-1)`.

use crate::study::{Shard, MAX_SHARDS};
use crate::SimError;

/// The Slurm task index variable.
pub const SLURM_ID: &str = "SLURM_ARRAY_TASK_ID";
/// The Slurm task count variable.
pub const SLURM_COUNT: &str = "SLURM_ARRAY_TASK_COUNT";
/// The Kubernetes Indexed Job index variable.
pub const K8S_INDEX: &str = "JOB_COMPLETION_INDEX";

fn error(reason: String) -> SimError {
    SimError::flag("--shard", reason)
}

/// Parses a whole number `text` of `what` (a flag or variable name) in `0..=max`.
fn number(text: &str, what: &str, max: usize) -> Result<usize, SimError> {
    match text.trim().parse::<usize>() {
        Ok(n) if n <= max => Ok(n),
        _ => Err(error(format!(
            "{what}={text:?} is not a whole number in 0..={max}"
        ))),
    }
}

/// The shard of `--shard TEXT` and `--shard-count`, reading variables through `env` for
/// `auto`; `None` without `--shard`.
pub fn parse(
    text: Option<&str>,
    count: Option<usize>,
    env: impl Fn(&str) -> Option<String>,
) -> Result<Option<Shard>, SimError> {
    let Some(text) = text else {
        return match count {
            Some(_) => Err(SimError::flag(
                "--shard-count",
                "is only used with --shard auto",
            )),
            None => Ok(None),
        };
    };
    if let Some(n) = count {
        if n == 0 || n > MAX_SHARDS {
            return Err(SimError::flag(
                "--shard-count",
                format!("{n} is not in 1..={MAX_SHARDS}"),
            ));
        }
    }
    let (index, n, names) = if text.trim() == "auto" {
        auto(count, &env)?
    } else {
        if count.is_some() {
            return Err(SimError::flag(
                "--shard-count",
                "is only used with --shard auto (K/N gives N)",
            ));
        }
        let (k, n) = text.split_once('/').ok_or_else(|| {
            error(format!(
                "{text:?} is neither K/N (shard K of N, 0-based, e.g. 0/4) nor auto"
            ))
        })?;
        let k = number(k, "K of --shard K/N", MAX_SHARDS)?;
        let n = number(n, "N of --shard K/N", MAX_SHARDS)?;
        (k, n, ("K", "N"))
    };
    if n == 0 {
        return Err(error(format!(
            "{} is 0: there must be at least one shard",
            names.1
        )));
    }
    if index >= n {
        return Err(error(format!(
            "{}={index} is not below {}={n} (shards are numbered 0 to N-1; a Slurm array \
             must be --array=0-{})",
            names.0,
            names.1,
            n - 1
        )));
    }
    Ok(Some(Shard { index, count: n }))
}

/// K, N and the names they came from, for `--shard auto`.
fn auto(
    count: Option<usize>,
    env: &impl Fn(&str) -> Option<String>,
) -> Result<(usize, usize, (&'static str, &'static str)), SimError> {
    match (env(SLURM_ID), env(K8S_INDEX)) {
        (Some(_), Some(_)) => Err(error(format!(
            "auto: both {SLURM_ID} and {K8S_INDEX} are set; give --shard K/N"
        ))),
        (Some(id), None) => {
            let k = number(&id, SLURM_ID, MAX_SHARDS)?;
            match count {
                Some(n) => Ok((k, n, (SLURM_ID, "--shard-count"))),
                None => {
                    let n = env(SLURM_COUNT).ok_or_else(|| {
                        error(format!(
                            "auto: {SLURM_ID} is set but {SLURM_COUNT} is not (give \
                             --shard-count N)"
                        ))
                    })?;
                    Ok((
                        k,
                        number(&n, SLURM_COUNT, MAX_SHARDS)?,
                        (SLURM_ID, SLURM_COUNT),
                    ))
                }
            }
        }
        (None, Some(index)) => {
            let k = number(&index, K8S_INDEX, MAX_SHARDS)?;
            let n = count.ok_or_else(|| {
                error(format!(
                    "auto: {K8S_INDEX} is set, but --shard-count N (the Job's completions) \
                     is not given"
                ))
            })?;
            Ok((k, n, (K8S_INDEX, "--shard-count")))
        }
        (None, None) => Err(error(format!(
            "auto: none of {SLURM_ID} (with {SLURM_COUNT}) or {K8S_INDEX} is set; run it as a \
             Slurm array task or an Indexed Job pod, or give --shard K/N"
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |name| {
            vars.iter()
                .find(|(n, _)| *n == name)
                .map(|(_, v)| (*v).to_owned())
        }
    }

    fn shard(index: usize, count: usize) -> Option<Shard> {
        Some(Shard { index, count })
    }

    #[test]
    fn explicit_shards_parse_and_are_range_checked() {
        let none = env(&[]);
        assert_eq!(parse(None, None, &none).unwrap(), None);
        assert_eq!(parse(Some("0/4"), None, &none).unwrap(), shard(0, 4));
        assert_eq!(parse(Some(" 3 / 4 "), None, &none).unwrap(), shard(3, 4));
        for bad in ["4/4", "0/0", "-1/4", "1", "a/b", "1/2/3", "0/1000001", ""] {
            let e = parse(Some(bad), None, &none).unwrap_err();
            assert!(e.to_string().starts_with("--shard: "), "{bad}: {e}");
        }
        let e = parse(Some("0/4"), Some(4), &none).unwrap_err();
        assert!(e.to_string().starts_with("--shard-count: "), "{e}");
        let e = parse(None, Some(4), &none).unwrap_err();
        assert!(e.to_string().starts_with("--shard-count: "), "{e}");
    }

    #[test]
    fn auto_reads_slurm_or_kubernetes_variables_and_names_them_when_wrong() {
        let slurm = env(&[(SLURM_ID, "2"), (SLURM_COUNT, "5")]);
        assert_eq!(parse(Some("auto"), None, &slurm).unwrap(), shard(2, 5));
        // A re-submitted subset of the array: --shard-count gives N.
        let subset = env(&[(SLURM_ID, "7"), (SLURM_COUNT, "2")]);
        assert_eq!(
            parse(Some("auto"), Some(20), &subset).unwrap(),
            shard(7, 20)
        );
        let k8s = env(&[(K8S_INDEX, "3")]);
        assert_eq!(parse(Some("auto"), Some(4), &k8s).unwrap(), shard(3, 4));

        type Vars<'a> = &'a [(&'a str, &'a str)];
        let cases: [(Vars, Option<usize>, &[&str]); 7] = [
            (&[], None, &[SLURM_ID, K8S_INDEX]),
            (&[(K8S_INDEX, "3")], None, &[K8S_INDEX, "--shard-count"]),
            (&[(K8S_INDEX, "x")], Some(4), &[K8S_INDEX, "\"x\""]),
            (&[(K8S_INDEX, "4")], Some(4), &[K8S_INDEX, "--shard-count"]),
            (&[(SLURM_ID, "1")], None, &[SLURM_ID, SLURM_COUNT]),
            (
                &[(SLURM_ID, "4"), (SLURM_COUNT, "4")],
                None,
                &[SLURM_ID, SLURM_COUNT],
            ),
            (
                &[(SLURM_ID, "1"), (K8S_INDEX, "1")],
                Some(2),
                &[SLURM_ID, K8S_INDEX],
            ),
        ];
        for (vars, count, names) in cases {
            let e = parse(Some("auto"), count, env(vars))
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("--shard: "), "{vars:?}: {e}");
            for name in names {
                assert!(e.contains(name), "{vars:?}: {e} should name {name}");
            }
        }
        let e = parse(Some("auto"), Some(0), &k8s).unwrap_err();
        assert!(e.to_string().starts_with("--shard-count: "), "{e}");
    }
}
