//! One axis of the pattern generator run offline (no physics) from a scenario, for the paper's
//! Figs. 5, 7, 9, 10, 12 and 13, and its three outputs (what `sim pattern` writes):
//! - `series.csv`: one row per sample, columns `t,tau,pref,paux,p,com,uref,uaux`
//!   (see [`zmp_core::Sample`]; `pref` is `pref(tau[k])`, `u = uref + uaux`). Numbers are written
//!   in Rust's shortest round-trip form, so the file is reproducible bit for bit.
//! - `summary.json`: [`Summary`].
//! - `plot.png`: stacked panels over wall time: reference ZMP, ZMP and CoM; the auxiliary ZMP
//!   (when there is one); the internal signal `u`; and `tau - t` (Fig. 13).

use std::fmt::Write as _;

use serde::Serialize;
use zmp_core::offline::{AuxSignal, InverseMode, OfflineRun};

use crate::offline::scenario::Scenario;
use crate::plot::{Figure, Panel, Series, PALETTE};
use crate::SimError;

/// Header row of `series.csv`.
pub const CSV_HEADER: &str = "t,tau,pref,paux,p,com,uref,uaux";

/// Size of `plot.png` in pixels.
pub const PLOT_SIZE: (u32, u32) = (1200, 1400);

/// The numbers of `summary.json`: the summary numbers of the [`OfflineRun`] itself
/// (`planned_finish_time` (docs/method.md#reference-zmp-of-a-walk), `finish_time`,
/// `time_shift`, `max_abs_com`, `max_zmp_error_after`, `resets` (eq. 24),
/// `tau_adjust_failures` (eq. 28), in seconds and metres), between what only the file adds:
/// the scenario, the number of samples and the last virtual time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary<'a> {
    /// The scenario file.
    pub scenario: String,
    /// Number of samples (rows of `series.csv`).
    pub samples: usize,
    /// The run's numbers, without its samples.
    #[serde(flatten)]
    pub run: &'a OfflineRun,
    /// Virtual time of the last sample \[s\].
    pub final_tau: Option<f64>,
}

impl<'a> Summary<'a> {
    /// The summary of `run`, a run of `scenario`.
    pub fn new(scenario: &Scenario, run: &'a OfflineRun) -> Self {
        Self {
            scenario: scenario.path.display().to_string(),
            samples: run.samples.len(),
            run,
            final_tau: run.samples.last().map(|s| s.tau),
        }
    }
}

/// The offline run of a scenario, with errors naming the scenario file.
pub fn run_scenario(scenario: &Scenario) -> Result<OfflineRun, SimError> {
    zmp_core::offline::run(&scenario.config).map_err(|source| SimError::ScenarioRun {
        path: scenario.path.clone(),
        source,
    })
}

/// `series.csv` of a run: [`CSV_HEADER`] and one row per sample.
pub fn series_csv(run: &OfflineRun) -> String {
    let mut csv = String::with_capacity(160 * (run.samples.len() + 1));
    csv.push_str(CSV_HEADER);
    csv.push('\n');
    for s in &run.samples {
        // Writing to a String cannot fail.
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{}",
            s.t, s.tau, s.pref, s.paux, s.p, s.com, s.uref, s.uaux
        );
    }
    csv
}

/// Largest finite `|v|` of an iterator (0 if none).
fn max_abs(values: impl Iterator<Item = f64>) -> f64 {
    values
        .filter(|v| v.is_finite())
        .fold(0.0, |m, v| m.max(v.abs()))
}

/// A short description of the auxiliary ZMP and inverse system, for the plot title.
fn describe(scenario: &Scenario) -> String {
    let aux = match scenario.config.aux {
        AuxSignal::None => "no aux ZMP".to_owned(),
        AuxSignal::Step {
            start,
            end,
            magnitude,
        } => format!("paux = {magnitude} m on [{start}, {end})"),
        AuxSignal::Sine {
            start,
            end,
            amplitude,
            frequency,
        } => format!("paux = {amplitude} sin({frequency} t) on [{start}, {end})"),
    };
    let poles = |p: Option<[f64; 3]>| {
        p.map_or("plain".to_owned(), |p| {
            format!("poles {}, {}, {}", p[0], p[1], p[2])
        })
    };
    let inverse = match scenario.config.inverse {
        InverseMode::None => "no inverse".to_owned(),
        InverseMode::Plain => "plain inverse".to_owned(),
        InverseMode::Stabilized { poles: p } => format!("stabilised inverse, {}", poles(Some(p))),
        InverseMode::Reset { reset_at, poles: p } => {
            format!("{} inverse, reset at {reset_at} s", poles(p))
        }
        InverseMode::Tau {
            reset_at,
            poles: p,
            window,
        } => format!(
            "{} inverse, reset + tau adjust at {reset_at} s (window {window} s)",
            poles(p)
        ),
    };
    let name = scenario.path.file_name().map_or_else(
        || scenario.path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    format!("{name}: {aux}; {inverse}")
}

/// The figure of `plot.png`.
///
/// A diverging CoM or `u` (the plain inverse of Fig. 7) is clipped to the range of the reference
/// signals when it exceeds twice their magnitude (plus a margin), so the other lines stay
/// readable; its legend says so.
pub fn figure(scenario: &Scenario, run: &OfflineRun) -> Figure {
    let s = &run.samples;
    let pts = |f: &dyn Fn(&zmp_core::Sample) -> f64| -> Vec<(f64, f64)> {
        s.iter().map(|x| (x.t, f(x))).collect()
    };
    let has_aux = !matches!(scenario.config.aux, AuxSignal::None);

    let ref_scale = max_abs(s.iter().flat_map(|x| [x.pref, x.p]));
    let com = Series::new("CoM x", PALETTE[2], pts(&|x| x.com));
    let com = if run.max_abs_com > 2.0 * ref_scale + 0.1 {
        Series {
            label: "CoM x (diverges; clipped)".into(),
            ..com.clipped()
        }
    } else {
        com
    };
    let mut zmp_series = vec![Series::new(
        "reference ZMP pref(tau)",
        PALETTE[0],
        pts(&|x| x.pref),
    )];
    if has_aux {
        // p[k] should equal pref(tau[k]) + paux[k-1] (one sample of delay, eq. 19).
        let target = s
            .iter()
            .enumerate()
            .map(|(k, x)| (x.t, x.pref + if k > 0 { s[k - 1].paux } else { 0.0 }))
            .collect();
        zmp_series.push(Series::new(
            "pref(tau) + paux (delayed 1 sample)",
            PALETTE[5],
            target,
        ));
    }
    zmp_series.push(Series::new("ZMP p", PALETTE[1], pts(&|x| x.p)));
    zmp_series.push(com);
    let mut panels = vec![Panel {
        y_label: "sagittal position [m]".into(),
        series: zmp_series,
    }];
    if has_aux {
        panels.push(Panel {
            y_label: "auxiliary ZMP [m]".into(),
            series: vec![Series::new("paux", PALETTE[5], pts(&|x| x.paux))],
        });
    }

    let uref_scale = max_abs(s.iter().map(|x| x.uref));
    let u_scale = max_abs(s.iter().map(|x| x.uref + x.uaux));
    let u = Series::new("u = uref + uaux", PALETTE[1], pts(&|x| x.uref + x.uaux));
    let u = if u_scale > 2.0 * uref_scale + 0.1 {
        Series {
            label: "u = uref + uaux (diverges; clipped)".into(),
            ..u.clipped()
        }
    } else {
        u
    };
    let mut u_series = vec![Series::new("uref = gp(tau)", PALETTE[0], pts(&|x| x.uref))];
    if !matches!(scenario.config.inverse, InverseMode::None) {
        u_series.push(u);
    }
    panels.push(Panel {
        y_label: "internal signal u [m/s]".into(),
        series: u_series,
    });
    panels.push(Panel {
        y_label: "tau - t [s]".into(),
        series: vec![Series::new(
            "virtual time shift tau - t",
            PALETTE[4],
            pts(&|x| x.tau - x.t),
        )],
    });

    Figure {
        title: describe(scenario),
        x_label: "t [s]".into(),
        panels,
        size: PLOT_SIZE,
        x_margin: 0.0,
    }
}
