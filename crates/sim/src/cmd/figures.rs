//! `sim figures --out DIR [--seed N]`: the paper's figures, regenerated from this code as PNGs.
//!
//! Offline (one axis of the pattern generator, no physics; the scenario files of
//! `scenarios/paper/`, drawn as `sim pattern` draws them):
//! `fig05.png` (fig5.toml), `fig07.png`, `fig09a.png`, `fig09b.png`, `fig10.png`, `fig12.png`,
//! and `fig13.png`, the virtual time `tau` of the Fig. 12 run against time.
//!
//! Closed loop (Section VI): one walk of `--steps` steps on random plates of ±30 mm
//! ([`AMPLITUDE`]) from `--seed` (0 unless changed), with tau adjust:
//! - `fig15.png`: CoM, measured ZMP and reference ZMP against time, sagittal (x) and lateral (y)
//!   panels, with dotted vertical lines where the support phase changes;
//! - `fig16.png`: `tau` and `tau - t` against time;
//! - `fig17.png`: the ground projection, `y` against `x` of the CoM, the measured and the
//!   reference ZMP, with the planned footholds;
//! - `fig18.png`: the same seed without tau adjust (stabilised inverse only), drawn as Fig. 15,
//!   with a red line at the fall if it fell; the title says how the run ended.
//!
//! Time in the closed-loop figures is the controller's time `t`, from the start of the control
//! (after the settling of `[fall].settle_time`), so that `tau = t` until the first reset.
//! `DIR` is checked first (a writable directory, or one that can be created), so a bad `--out`
//! fails before any walk. Every figure is computed and rendered in memory before `DIR` is
//! written; the PNGs are then written to temporary files and renamed once all are written
//! ([`output::write_files`]).

use std::sync::atomic::AtomicBool;

use mujoco::Data;
use plotters::style::RGBColor;
use zmp_core::offline::OfflineRun;

use crate::cmd::cli::FiguresArgs;
use crate::cmd::output;
use crate::config::{Variant, WalkConfig};
use crate::control::gait::GaitPlan;
use crate::offline::pattern::{self, run_scenario};
use crate::offline::scenario;
use crate::plot::{self, Figure, Mark, Panel, Series, PALETTE};
use crate::run::outcome::Outcome;
use crate::run::walk::{
    run as run_walk, CycleRecord, TerrainSpec, WalkEvent, WalkObserver, WalkResult, WalkSpec,
};
use crate::world::kinematics::Side;
use crate::world::scene::RobotModel;
use crate::SimError;

/// Plate height amplitude of Figs. 15-18 [m] (the paper's ±30 mm).
pub const AMPLITUDE: f64 = 0.03;

/// Size of the time-series PNGs in pixels.
const SIZE: (u32, u32) = (1400, 900);

/// The offline figures: (file, scenario, figure number, the paper's caption).
const OFFLINE: [(&str, &str, &str, &str); 6] = [
    (
        "fig05.png",
        "fig5.toml",
        "Fig. 5",
        "Process of pattern generation",
    ),
    (
        "fig07.png",
        "fig7.toml",
        "Fig. 7",
        "Adding auxiliary ZMP using an inverse system",
    ),
    (
        "fig09a.png",
        "fig9a.toml",
        "Fig. 9a",
        "Auxiliary ZMP (step) through a stabilized inverse system",
    ),
    (
        "fig09b.png",
        "fig9b.toml",
        "Fig. 9b",
        "Auxiliary ZMP (50 rad/s sine) through a stabilized inverse system",
    ),
    (
        "fig10.png",
        "fig10.toml",
        "Fig. 10",
        "Resetting an inverse system to avoid divergence",
    ),
    (
        "fig12.png",
        "fig12.toml",
        "Fig. 12",
        "Modified ZMP by shifting virtual time",
    ),
];

/// Records every cycle and event of a walk (offline use: it allocates).
#[derive(Debug, Default)]
pub struct Recorder {
    pub cycles: Vec<CycleRecord>,
    pub events: Vec<(f64, WalkEvent)>,
}

impl WalkObserver for Recorder {
    fn cycle(&mut self, _: &Data, record: &CycleRecord) -> Result<(), SimError> {
        self.cycles.push(*record);
        Ok(())
    }
    fn event(&mut self, t: f64, event: &WalkEvent) -> Result<(), SimError> {
        self.events.push((t, *event));
        Ok(())
    }
}

/// A recorded closed-loop walk.
pub struct RecordedWalk {
    pub variant: Variant,
    pub seed: u64,
    pub plan: GaitPlan,
    pub record: Recorder,
    pub result: WalkResult,
}

impl RecordedWalk {
    /// Start of the control (simulation time of the first cycle).
    fn t0(&self) -> f64 {
        self.record.cycles.first().map_or(0.0, |c| c.t)
    }

    /// `(t, f(cycle))` over the run, `t` from the start of the control.
    fn series(&self, f: impl Fn(&CycleRecord) -> f64) -> Vec<(f64, f64)> {
        let t0 = self.t0();
        self.record
            .cycles
            .iter()
            .map(|c| (c.t - t0, f(c)))
            .collect()
    }

    /// Times of the support-phase changes, from the start of the control.
    fn phase_changes(&self) -> Vec<f64> {
        let t0 = self.t0();
        self.record
            .events
            .iter()
            .filter(|(_, e)| matches!(e, WalkEvent::PhaseChange { .. }))
            .map(|(t, _)| t - t0)
            .collect()
    }

    /// How the run ended, for titles.
    fn ending(&self) -> String {
        let steps = self.plan.params().steps;
        match self.result.outcome {
            Outcome::Walked => format!("walked all {steps} steps"),
            Outcome::Fell { time, reason } => format!(
                "fell at t = {:.2} s ({}) after {} of {steps} steps",
                time - self.t0(),
                reason.describe(),
                self.result.steps_completed
            ),
            Outcome::Interrupted => "interrupted".into(),
        }
    }

    fn describe(&self) -> String {
        format!(
            "plates ±{:.0} mm, seed {}, {}",
            AMPLITUDE * 1e3,
            self.seed,
            match self.variant {
                Variant::Tau => "tau adjust",
                Variant::NoTau => "no tau adjust",
                Variant::OpenLoop => "open loop",
            }
        )
    }
}

/// Runs and records one walk of `config` on the plates of `seed` ([`AMPLITUDE`]).
pub fn record_walk(
    seed: u64,
    config: &WalkConfig,
    variant: Variant,
    model: &RobotModel,
) -> Result<RecordedWalk, SimError> {
    let spec = WalkSpec {
        terrain: TerrainSpec::Random {
            seed,
            amplitude: AMPLITUDE,
        },
        config: config.clone(),
        variant,
        model: model.clone(),
    };
    let mut record = Recorder::default();
    let result = run_walk(&spec, &mut record, &AtomicBool::new(false))?;
    Ok(RecordedWalk {
        variant,
        seed,
        plan: GaitPlan::new(config.plan),
        record,
        result,
    })
}

/// Fig. 15 (and 18): CoM, measured and reference ZMP against time, one panel per axis, dotted
/// lines at the support-phase changes and a red line at a fall.
pub fn time_profile_figure(walk: &RecordedWalk, title: &str) -> Figure {
    let changes = walk.phase_changes();
    let fall = match walk.result.outcome {
        Outcome::Fell { time, .. } => Some(time - walk.t0()),
        _ => None,
    };
    let panel = |axis: usize, name: &str, direction: &str| {
        let mut series = vec![
            Series::new(
                format!("reference ZMP {name}"),
                PALETTE[0],
                walk.series(|c| c.report.pref[axis]),
            ),
            Series {
                width: 1,
                ..Series::new(
                    format!("measured ZMP {name}"),
                    PALETTE[1],
                    walk.series(|c| c.measurement.zmp.map_or(f64::NAN, |p| p[axis])),
                )
                .clipped()
            },
            Series::new(
                format!("measured CoM {name}"),
                PALETTE[3],
                walk.series(|c| c.com[axis]),
            ),
            Series::vertical_lines("support phase change", RGBColor(120, 120, 120), &changes),
        ];
        if let Some(t) = fall {
            series.push(Series {
                width: 2,
                ..Series::vertical_lines("fall", PALETTE[2], &[t])
            });
        }
        Panel {
            y_label: format!("{name} ({direction}) [m]"),
            series,
        }
    };
    Figure {
        title: title.into(),
        x_label: "controller time t [s]".into(),
        panels: vec![panel(0, "x", "sagittal"), panel(1, "y", "lateral")],
        size: SIZE,
        x_margin: 0.0,
    }
}

/// Fig. 16: virtual time against time, and its shift `tau - t`.
pub fn virtual_time_figure(walk: &RecordedWalk, title: &str) -> Figure {
    let t = walk.series(|_| 0.0);
    Figure {
        title: title.into(),
        x_label: "controller time t [s]".into(),
        panels: vec![
            Panel {
                y_label: "virtual time tau [s]".into(),
                series: vec![
                    Series::new("tau", PALETTE[4], walk.series(|c| c.report.tau)),
                    Series {
                        width: 1,
                        ..Series::new(
                            "tau = t (no shift)",
                            PALETTE[0],
                            t.iter().map(|p| (p.0, p.0)).collect(),
                        )
                    },
                ],
            },
            Panel {
                y_label: "tau - t [s]".into(),
                series: vec![Series::new(
                    "time shift tau - t",
                    PALETTE[4],
                    walk.series(|c| c.report.tau)
                        .into_iter()
                        .map(|(t, tau)| (t, tau - t))
                        .collect(),
                )],
            },
        ],
        size: SIZE,
        x_margin: 0.0,
    }
}

/// Fig. 17: the ground projection, `y` against `x`.
pub fn ground_projection_figure(walk: &RecordedWalk, title: &str) -> Figure {
    let xy = |f: &dyn Fn(&CycleRecord) -> Option<[f64; 2]>| -> Vec<(f64, f64)> {
        walk.record
            .cycles
            .iter()
            .map(|c| f(c).map_or((f64::NAN, f64::NAN), |p| (p[0], p[1])))
            .collect()
    };
    let steps = walk.plan.params().steps;
    let footholds = (0..=steps)
        .flat_map(|done| [Side::Right, Side::Left].map(|side| walk.plan.foothold(side, done)))
        .map(|h| (h.x, h.y))
        .fold(Vec::new(), |mut v: Vec<(f64, f64)>, p| {
            if !v.contains(&p) {
                v.push(p);
            }
            v
        });
    Figure {
        title: title.into(),
        x_label: "x (walking direction) [m]".into(),
        panels: vec![Panel {
            y_label: "y (lateral) [m]".into(),
            series: vec![
                Series::new("reference ZMP", PALETTE[0], xy(&|c| Some(c.report.pref))),
                Series {
                    width: 1,
                    ..Series::new("measured ZMP", PALETTE[1], xy(&|c| c.measurement.zmp)).clipped()
                },
                Series::new(
                    "measured CoM",
                    PALETTE[3],
                    xy(&|c| Some([c.com[0], c.com[1]])),
                ),
                Series::new("planned footholds (sole centres)", PALETTE[5], footholds)
                    .with_mark(Mark::Points),
            ],
        }],
        size: (1400, 700),
        x_margin: 0.03,
    }
}

/// Fig. 13: the virtual time of the Fig. 12 run.
pub fn offline_virtual_time_figure(run: &OfflineRun) -> Figure {
    let s = &run.samples;
    Figure {
        title: format!(
            "Fig. 13: Virtual time tau of the Fig. 12 run (fig12.toml; finishes {} earlier than planned)",
            run.time_shift.map_or("never".to_owned(), |d| format!("{d:.3} s"))
        ),
        x_label: "t [s]".into(),
        panels: vec![
            Panel {
                y_label: "virtual time tau [s]".into(),
                series: vec![
                    Series::new("tau", PALETTE[4], s.iter().map(|x| (x.t, x.tau)).collect()),
                    Series {
                        width: 1,
                        ..Series::new("tau = t (no shift)", PALETTE[0], s.iter().map(|x| (x.t, x.t)).collect())
                    },
                ],
            },
            Panel {
                y_label: "tau - t [s]".into(),
                series: vec![Series::new(
                    "time shift tau - t",
                    PALETTE[4],
                    s.iter().map(|x| (x.t, x.tau - x.t)).collect(),
                )],
            },
        ],
        size: SIZE,
        x_margin: 0.0,
    }
}

fn render(name: &str, figure: &Figure) -> Result<(String, Vec<u8>), SimError> {
    let png = plot::render_png(figure).map_err(|e| SimError::Plot {
        what: name.to_owned(),
        reason: e.to_string(),
    })?;
    Ok((name.to_owned(), png))
}

/// Runs the command.
pub fn run(args: &FiguresArgs) -> Result<(), SimError> {
    let config = args.config.load(args.steps)?;
    let model = args.config.model();
    output::check_dir("--out", &args.out)?;
    let mut pngs = Vec::new();
    for (file, scenario_file, number, caption) in OFFLINE {
        let scenario = scenario::load_paper(scenario_file, args.scenarios.as_deref())?;
        let run = run_scenario(&scenario)?;
        let figure = pattern::figure(&scenario, &run);
        let title = format!("{number}: {caption} ({})", figure.title);
        pngs.push(render(file, &Figure { title, ..figure })?);
        if number == "Fig. 12" {
            pngs.push(render("fig13.png", &offline_virtual_time_figure(&run))?);
        }
    }

    let tau = record_walk(args.seed, &config, Variant::Tau, &model)?;
    let no_tau = record_walk(args.seed, &config, Variant::NoTau, &model)?;
    let fig15 = format!(
        "Fig. 15: Time profile of CoM and ZMP on uneven floor ({}): {}",
        tau.describe(),
        tau.ending()
    );
    pngs.push(render("fig15.png", &time_profile_figure(&tau, &fig15))?);
    let fig16 = format!(
        "Fig. 16: Virtual time tau ({}): final shift {:+.3} s, {} resets",
        tau.describe(),
        tau.result.time_shift,
        tau.result.resets
    );
    pngs.push(render("fig16.png", &virtual_time_figure(&tau, &fig16))?);
    let fig17 = format!(
        "Fig. 17: Ground projection of CoM and ZMP on uneven floor ({})",
        tau.describe()
    );
    pngs.push(render(
        "fig17.png",
        &ground_projection_figure(&tau, &fig17),
    )?);
    let fig18 = format!(
        "Fig. 18: Walking on uneven floor without tau adjust ({}): {}",
        no_tau.describe(),
        no_tau.ending()
    );
    pngs.push(render("fig18.png", &time_profile_figure(&no_tau, &fig18))?);

    let files: Vec<(&str, &[u8])> = pngs
        .iter()
        .map(|(name, png)| (name.as_str(), png.as_slice()))
        .collect();
    output::write_files(&args.out, &files)?;
    println!(
        "wrote {} figures to {}; seed {}: with tau adjust {}, without {}",
        pngs.len(),
        args.out.display(),
        args.seed,
        tau.ending(),
        no_tau.ending()
    );
    Ok(())
}
