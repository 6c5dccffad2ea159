//! The figure of a study's success rates, `success.png`.

use super::grid::Grid;
use super::stats::SuccessRate;
use crate::config::Variant;
use crate::plot::{Figure, Mark, Panel, Series, PALETTE};

/// Size of `success.png` in pixels.
pub const PLOT_SIZE: (u32, u32) = (1100, 700);

/// The figure of `success.png`: rate against amplitude in mm, one line per variant and
/// configuration, with the intervals. The lines are drawn side by side, offset by a small
/// fraction of the amplitude range, so that their bars do not hide each other.
pub fn success_figure(
    grid: &Grid,
    rates: &[SuccessRate],
    variants: &[Variant],
    subtitle: &str,
) -> Figure {
    let amplitudes_mm: Vec<f64> = rates.iter().map(|r| 1e3 * r.amplitude).collect();
    let span = amplitudes_mm.iter().copied().fold(0.0, f64::max)
        - amplitudes_mm.iter().copied().fold(f64::INFINITY, f64::min);
    let offset_unit = if span > 0.0 { 0.006 * span } else { 0.02 };
    let lines: Vec<(usize, Variant)> = (0..grid.configs.len())
        .flat_map(|c| variants.iter().map(move |&v| (c, v)))
        .collect();
    let series = lines
        .iter()
        .enumerate()
        .map(|(i, &(config, variant))| {
            let offset = (i as f64 - (lines.len() as f64 - 1.0) / 2.0) * offset_unit;
            let of_line = || {
                rates
                    .iter()
                    .filter(move |r| r.variant == variant && r.config == config)
                    .filter_map(|r| {
                        r.rate
                            .map(|(rate, ci)| (1e3 * r.amplitude + offset, rate, ci))
                    })
            };
            let label = grid.label(config);
            let name = if label.is_empty() {
                format!("{} (walked / runs, 95 % Wilson interval)", variant.name())
            } else {
                format!("{} {label}", variant.name())
            };
            let colour = [1, 3, 2, 0][Variant::EVERY
                .iter()
                .position(|v| *v == variant)
                .unwrap_or(0)];
            Series::new(
                name,
                PALETTE[(colour + 4 * config) % PALETTE.len()],
                of_line().map(|(x, rate, _)| (x, rate)).collect(),
            )
            .with_mark(Mark::LinePoints)
            .with_intervals(of_line().map(|(x, _, (lo, hi))| (x, lo, hi)).collect())
        })
        .collect();
    Figure {
        title: format!("Success rate vs plate height amplitude ({subtitle})"),
        x_label: "plate height amplitude a (heights uniform in [-a, a]) [mm]".into(),
        panels: vec![Panel {
            y_label: "success rate (walked / runs) [-]".into(),
            series,
        }],
        size: PLOT_SIZE,
        x_margin: 0.05,
    }
}
