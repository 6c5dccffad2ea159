//! Paired comparison of two variants of one sweep, seed by seed (`sim sweep pair`).
//!
//! A sweep walks every variant on the same plates (the same seed and amplitude give the same
//! terrain), so two variants can be compared walk by walk instead of by their medians. For
//! each amplitude and configuration of the sweep, over the seeds that both variants walked
//! (outcome "walked" and the metric present in both):
//!
//! - the differences `d = metric(variant) - metric(baseline)`, their median and how many are
//!   below, above and equal to 0;
//! - the two-sided sign test of "neither variant tends lower": with `n` the non-zero
//!   differences and `k` the smaller of the counts below and above,
//!   `p = min(1, 2 sum_{i <= k} C(n, i) / 2^n)`, computed in logarithms so that it neither
//!   overflows nor underflows for any `n`.
//!
//! docs/paper-loop.md reports the time shift of eq. (28) against its Fig. 18 baseline this way.

use std::collections::BTreeMap;
use std::path::Path;

use crate::config::Variant;
use crate::fsutil::DirLock;
use crate::study::error::StudyError;
use crate::study::store::{read_rows, read_study};
use crate::study::table::{Metrics, RunResult};

/// A metric of `runs.csv` that pairs can compare.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum Metric {
    SsZmpErrorMedian,
    SsZmpErrorP95,
    SoleEdgeFraction,
    TimeShift,
    Resets,
    ComDriftLast,
    LandingErrorMax,
}

impl Metric {
    /// The column's name in `runs.csv`.
    pub fn name(self) -> &'static str {
        match self {
            Metric::SsZmpErrorMedian => "ss_zmp_error_median",
            Metric::SsZmpErrorP95 => "ss_zmp_error_p95",
            Metric::SoleEdgeFraction => "sole_edge_fraction",
            Metric::TimeShift => "time_shift",
            Metric::Resets => "resets",
            Metric::ComDriftLast => "com_drift_last",
            Metric::LandingErrorMax => "landing_error_max",
        }
    }

    /// The metric's value in `m` (`None` where `runs.csv` leaves it empty).
    fn of(self, m: &Metrics) -> Option<f64> {
        match self {
            Metric::SsZmpErrorMedian => m.ss_zmp_error_median,
            Metric::SsZmpErrorP95 => m.ss_zmp_error_p95,
            Metric::SoleEdgeFraction => m.sole_edge_fraction,
            Metric::TimeShift => Some(m.time_shift),
            Metric::Resets => Some(m.resets as f64),
            Metric::ComDriftLast => m.com_drift_last,
            Metric::LandingErrorMax => m.landing_error_max,
        }
    }
}

/// The comparison of one amplitude and configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Paired {
    pub amplitude: f64,
    /// `key=value` of the configuration (empty without swept keys).
    pub label: String,
    /// Seeds that both variants walked, with the metric in both.
    pub pairs: usize,
    /// Median of the differences (`None` without pairs).
    pub median: Option<f64>,
    pub lower: usize,
    pub higher: usize,
    pub equal: usize,
    /// Two-sided sign test (1 without non-zero differences).
    pub p: f64,
}

/// Compares `variant` with `baseline` in the sweep directory `dir` on `metric`: one
/// [`Paired`] per amplitude and configuration, in the sweep's order. Both variants must be
/// in the sweep.
pub fn pair(
    dir: &Path,
    variant: Variant,
    baseline: Variant,
    metric: Metric,
) -> Result<Vec<Paired>, StudyError> {
    let _lock = DirLock::shared(dir)?.ok_or_else(|| StudyError::InputLocked {
        dir: dir.to_owned(),
    })?;
    let study = read_study(dir)?.ok_or_else(|| StudyError::NoDefinition {
        dir: dir.to_owned(),
    })?;
    for v in [variant, baseline] {
        if !study.definition().variants.contains(&v) {
            return Err(StudyError::VariantNotSwept {
                dir: dir.to_owned(),
                variant: v.name(),
            });
        }
    }
    let plan = study.plan();
    let indices = study.indices();
    let back = read_rows(dir, &study, &study.ids(&indices), plan.count(study.shard()))?;
    // (amplitude's bits, configuration) -> seed -> (variant's value, baseline's value).
    type Values = (Option<f64>, Option<f64>);
    let mut groups: BTreeMap<(u64, usize), BTreeMap<u64, Values>> = BTreeMap::new();
    for row in &back.rows {
        let spec = plan.spec(row.index);
        let RunResult::Walked(m) = &row.result else {
            continue;
        };
        let entry = groups
            .entry((spec.amplitude.to_bits(), spec.config))
            .or_default()
            .entry(spec.seed)
            .or_default();
        if spec.variant == variant {
            entry.0 = metric.of(m);
        } else if spec.variant == baseline {
            entry.1 = metric.of(m);
        }
    }
    let mut out = Vec::new();
    for &amplitude in &plan.amplitudes {
        for config in 0..plan.configs {
            let mut d: Vec<f64> = groups
                .get(&(amplitude.to_bits(), config))
                .into_iter()
                .flat_map(|seeds| seeds.values())
                .filter_map(|&(v, b)| Some(v? - b?))
                .filter(|x| x.is_finite())
                .collect();
            d.sort_by(f64::total_cmp);
            let lower = d.iter().filter(|&&x| x < 0.0).count();
            let higher = d.iter().filter(|&&x| x > 0.0).count();
            out.push(Paired {
                amplitude,
                label: study.grid().label(config),
                pairs: d.len(),
                median: median(&d),
                lower,
                higher,
                equal: d.len() - lower - higher,
                p: sign_test(lower, higher),
            });
        }
    }
    Ok(out)
}

/// Median of sorted `d` (the mean of the two middle values for an even count).
fn median(d: &[f64]) -> Option<f64> {
    let n = d.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(d[n / 2]),
        _ => Some(0.5 * (d[n / 2 - 1] + d[n / 2])),
    }
}

/// The two-sided sign test of the module doc for `lower` and `higher` non-zero differences.
pub fn sign_test(lower: usize, higher: usize) -> f64 {
    let n = lower + higher;
    if n == 0 {
        return 1.0;
    }
    let k = lower.min(higher);
    // ln C(n, i) - n ln 2, summed over i <= k by log-sum-exp.
    let ln2n = n as f64 * std::f64::consts::LN_2;
    let mut ln_c = 0.0;
    let mut terms = Vec::with_capacity(k + 1);
    for i in 0..=k {
        if i > 0 {
            ln_c += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        terms.push(ln_c - ln2n);
    }
    let top = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let sum: f64 = terms.iter().map(|t| (t - top).exp()).sum();
    (2.0 * (top + sum.ln()).exp()).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact binomial sums, by integer arithmetic.
    fn exact(lower: u64, higher: u64) -> f64 {
        let n = lower + higher;
        let k = lower.min(higher);
        let mut c: u128 = 1;
        let mut sum: u128 = 0;
        for i in 0..=k {
            if i > 0 {
                c = c * u128::from(n - i + 1) / u128::from(i);
            }
            sum += c;
        }
        (2.0 * sum as f64 / 2f64.powi(n as i32)).min(1.0)
    }

    #[test]
    fn the_sign_test_matches_the_exact_binomial_sum() {
        // n = 10, k = 1: 2 (1 + 10) / 1024 (to rounding: the sum is taken in logarithms).
        assert!((sign_test(1, 9) - 22.0 / 1024.0).abs() < 1e-15);
        for (lo, hi) in [
            (0, 5),
            (3, 3),
            (21, 78),
            (16, 84),
            (50, 50),
            (0, 100),
            (40, 60),
        ] {
            let got = sign_test(lo, hi);
            let want = exact(lo as u64, hi as u64);
            assert!(
                (got - want).abs() <= 1e-12 * want.max(1e-300),
                "{lo}/{hi}: {got} {want}"
            );
            assert_eq!(sign_test(hi, lo), got);
        }
        assert_eq!(sign_test(0, 0), 1.0);
        // Large n neither overflows nor underflows to a wrong value.
        let p = sign_test(50_000, 50_000);
        assert!(p > 0.99 && p <= 1.0, "{p}");
        let p = sign_test(10, 100_000);
        assert!(p == 0.0 || p < 1e-300, "{p}");
        assert!(sign_test(4_900, 5_100).is_finite());
    }

    #[test]
    fn the_median_of_an_even_count_is_the_mean_of_the_middle_two() {
        assert_eq!(median(&[]), None);
        assert_eq!(median(&[1.0]), Some(1.0));
        assert_eq!(median(&[1.0, 2.0, 4.0, 8.0]), Some(3.0));
    }
}
