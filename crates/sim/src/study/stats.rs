//! The statistics of a study: per (amplitude, configuration, variant), the success rate with its
//! 95 % Wilson score interval and the median tracking error of the walks that walked.

use super::plan::Plan;
use super::table::{Row, RunResult};
use crate::config::Variant;
use crate::run::tracking::quantiles;

/// The standard normal quantile of 97.5 %: the `z` of a two-sided 95 % interval.
pub const Z_95: f64 = 1.959_963_984_540_054;

/// The Wilson score interval of a binomial proportion: `successes` out of `n` trials, normal
/// quantile `z` ([`Z_95`] for 95 %). `None` for `n = 0` or `successes > n`.
///
/// With `p = successes / n`, the interval is
/// `(p + z^2 / 2n ± z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n)`, clamped to `[0, 1]`
/// against rounding. Unlike the normal approximation it stays inside `[0, 1]` and is not
/// degenerate at 0 or `n` successes.
pub fn wilson_interval(successes: usize, n: usize, z: f64) -> Option<(f64, f64)> {
    if n == 0 || successes > n {
        return None;
    }
    let n = n as f64;
    let p = successes as f64 / n;
    let z2 = z * z;
    let denominator = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denominator;
    let half = z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / denominator;
    Some(((centre - half).max(0.0), (centre + half).min(1.0)))
}

/// One line of `success.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct SuccessRate {
    pub amplitude: f64,
    /// Index of the configuration in the grid.
    pub config: usize,
    pub variant: Variant,
    /// Finished runs without errors.
    pub runs: usize,
    pub walked: usize,
    /// `walked / runs` and its 95 % Wilson interval; `None` without runs.
    pub rate: Option<(f64, (f64, f64))>,
    /// Median over the walks that walked of their single-support ZMP error median \[m\]
    /// ([`crate::run::tracking`]); `None` without such walks.
    pub ss_zmp_error_median: Option<f64>,
}

/// The success rate of every (amplitude, configuration, variant) of `plan`, in that order,
/// over the finished `rows`.
pub fn success_rates(plan: &Plan, rows: &[Row]) -> Vec<SuccessRate> {
    let mut counts = vec![(0usize, 0usize, Vec::new()); plan.cells()];
    for row in rows {
        let (runs, walked, medians) = &mut counts[plan.cell(row.index)];
        match &row.result {
            RunResult::Walked(m) => {
                *runs += 1;
                *walked += 1;
                medians.extend(m.ss_zmp_error_median);
            }
            RunResult::Fell { .. } => *runs += 1,
            RunResult::Error(_) => {}
        }
    }
    let nv = plan.variants.len();
    counts
        .into_iter()
        .enumerate()
        .map(|(cell, (runs, walked, mut medians))| SuccessRate {
            amplitude: plan.amplitudes[cell / (nv * plan.configs)],
            config: (cell / nv) % plan.configs,
            variant: plan.variants[cell % nv],
            runs,
            walked,
            rate: wilson_interval(walked, runs, Z_95).map(|ci| (walked as f64 / runs as f64, ci)),
            ss_zmp_error_median: quantiles(&mut medians).0,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_matches_hand_computed_values() {
        // 90/100: p = 0.9, z^2/n = 0.038415; centre 0.919207 / 1.038415 = 0.885203,
        // half-width 1.959964 sqrt(0.0009 + 0.0000960) / 1.038415 = 0.059568.
        let (lo, hi) = wilson_interval(90, 100, Z_95).unwrap();
        assert!((lo - 0.825_634).abs() < 1e-5, "{lo}");
        assert!((hi - 0.944_771).abs() < 1e-5, "{hi}");
        // 0/10: centre = half-width = 0.192073 / 1.38415 = 0.138766.
        let (lo, hi) = wilson_interval(0, 10, Z_95).unwrap();
        assert_eq!(lo, 0.0);
        assert!((hi - 0.277_533).abs() < 1e-5, "{hi}");
        // Symmetric: 10/10 mirrors 0/10.
        let (lo, hi) = wilson_interval(10, 10, Z_95).unwrap();
        assert!((lo - 0.722_467).abs() < 1e-5, "{lo}");
        assert!((hi - 1.0).abs() < 1e-15, "{hi}");
        // 5/10: centred on 0.5, half-width 1.96 sqrt(0.025 + 0.0096) / 1.38415 = 0.263407.
        let (lo, hi) = wilson_interval(5, 10, Z_95).unwrap();
        assert!((lo + hi - 1.0).abs() < 1e-12);
        assert!((hi - 0.5 - 0.263_407).abs() < 1e-5, "{hi}");
        assert_eq!(wilson_interval(0, 0, Z_95), None);
        assert_eq!(wilson_interval(3, 2, Z_95), None);
    }
}
