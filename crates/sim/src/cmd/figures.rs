//! `sim figures --out DIR [--seed N]`: the paper's figures, regenerated from this code as PNGs,
//! and one figure of the walk quality of docs/method.md#how-a-walk-is-judged (`zmp_tracking.png`).
//!
//! Offline (one axis of the pattern generator, no physics; the scenario files of
//! `scenarios/paper/`, drawn as `sim pattern` draws them):
//! `fig05.png` (fig5.toml), `fig07.png`, `fig09a.png`, `fig09b.png`, `fig10.png`, `fig12.png`,
//! and `fig13.png`, the virtual time `tau` of the Fig. 12 run against time.
//!
//! Closed loop (Section VI): one walk of `--steps` steps on random plates of ±30 mm
//! ([`AMPLITUDE`], or `--amplitude`) from `--seed` (0 unless changed), with tau adjust:
//! - `fig15.png`: CoM, measured ZMP and reference ZMP against time, sagittal (x) and lateral (y)
//!   panels, with dotted vertical lines where the support phase changes; each panel's y range
//!   covers all three signals, so the measured ZMP never leaves it;
//! - `fig16.png`: `tau` and `tau - t` against time;
//! - `fig17.png`: the ground projection, `y` against `x` of the CoM, the measured and the
//!   reference ZMP, with the planned footholds;
//! - `fig18.png`: the paper's Fig. 18 baseline, the same seed "without using eq. (28)" (the
//!   variant `no-time-shift`: the same resets, virtual time not shifted), drawn as Fig. 15,
//!   with a red line at the fall if it fell; the title says how the run ended;
//! - `zmp_tracking.png` (not a figure of the paper, hence no number): the walk of Figs. 15-17
//!   seen from its stance soles. For every single-support cycle as the tracking metrics count
//!   it ([`crate::run::tracking::SupportSample`]: one foot carries more than 90 % of the
//!   vertical force), the measured centre of pressure of the stance foot in its sole's frame
//!   (origin at the sole centre, x forward along the sole) and the commanded ZMP
//!   `pref + paux` relative to the sole centre commanded for that foot, one line per single
//!   support, over the sole outline (the sole geom's half-sizes,
//!   [`crate::run::tracking::sole_half_sizes`]). The y axis points to the sole's outer edge:
//!   left soles as they are, right soles mirrored, so that both feet's inner and outer edges
//!   coincide. The title gives the walk's single-support tracking error (median and 95th
//!   percentile) from its own [`crate::run::tracking::TrackingMetrics`], which compares the
//!   centre of pressure of both feet in the plan's frame: it is the distance between the two
//!   kinds of line wherever the other foot carries nothing and the sole lies flat and
//!   unyawed;
//! - `step_durations.png` (not a figure of the paper either): the real-time duration of each
//!   step (single plus double support, [`crate::run::tracking`]) of the walk of Figs. 15-17,
//!   and of the same walk with the support polygon's auxiliary ZMP (Section II.B,
//!   `[support_polygon]`) switched the other way, against the planned duration: the side
//!   effect of eq. (28) on the walking speed;
//! - `fig16_force.png` (Fig. 16 for a sustained force, not in the paper) and
//!   `step_durations_force.png`: `tau - t` against time and the step durations of a walk of
//!   `--steps` steps on flat ground, tau variant, under a sustained force of 50 N forward at
//!   the waist ([`FORCE_FIGURE_FORCE`], `[external_force]`) through the walk, with Section
//!   II.A off, on with the estimated force through `paux` (the paper's form), on with it
//!   through the preview reference (`[force_compensation].path = "reference"`), and on with it
//!   split between the two (`path = "split"`, the configuration's `auxiliary_share` through
//!   `paux`; docs/external-force.md). In the default loop (the plain inverse, reset every
//!   0.2 s) the split walk is the one whose speed follows the force
//!   (docs/external-force.md#the-walking-speed-under-a-sustained-force).
//!
//! Time in the closed-loop figures is the controller's time `t`, from the start of the control
//! (after the settling of `[fall].settle_time`), so that `tau = t` until the first reset.
//! `DIR` is checked first (a writable directory, or one that can be created), so a bad `--out`
//! fails before any walk. Every figure is computed and rendered in memory before `DIR` is
//! written; the PNGs are then written to temporary files and renamed once all are written
//! ([`fsutil::write_files`]).
//!
//! SIGINT, SIGTERM and SIGHUP end the command within [`signals::POLL`], in any phase (the
//! offline runs, the walks, the drawing), with exit status 128 + N; `DIR` is then not written,
//! or, when the signal came while the PNGs were being renamed into place, holds all of them
//! ([`signals::run_interruptible`]).

use std::sync::atomic::AtomicBool;

use mujoco::Data;
use plotters::style::RGBColor;
use zmp_core::offline::OfflineRun;

use crate::cmd::cli::FiguresArgs;
use crate::cmd::signals::{self, Work};
use crate::config::{CompensationMode, CompensationPath, Variant, WalkConfig};
use crate::control::gait::GaitPlan;
use crate::fsutil;
use crate::offline::pattern::{self, run_scenario};
use crate::offline::scenario;
use crate::plot::{self, Figure, Mark, Panel, Series, PALETTE};
use crate::run::outcome::{Outcome, OutcomeName};
use crate::run::tracking::{sole_half_sizes, SupportSample, EDGE_MARGIN};
use crate::run::walk::{
    prepare, CycleRecord, ObserverError, TerrainSpec, WalkEvent, WalkObserver, WalkResult, WalkSpec,
};
use crate::world::robot::RobotIndex;
use crate::world::scene::RobotModel;
use crate::world::side::{Feet, Side};
use crate::world::terrain::check_amplitude;
use crate::SimError;

/// Plate height amplitude of Figs. 15-18 \[m\] (the paper's ±30 mm).
pub const AMPLITUDE: f64 = 0.03;

/// The sustained force of `fig16_force.png` `[fx, fy]` \[N\]: 50 N forward (the target).
pub const FORCE_FIGURE_FORCE: [f64; 2] = [50.0, 0.0];

/// Size of the time-series PNGs in pixels.
const SIZE: (u32, u32) = (1400, 900);

/// Width of `zmp_tracking.png` in pixels; its height is chosen so that a metre is about as long
/// in y as in x, and the sole keeps its shape.
const SOLE_FIGURE_WIDTH: u32 = 1400;

/// Pixels of a one-panel figure outside its chart `(width, height)`: the y-label area and the
/// margins across, the title, the x-label area and the margins down.
const CHART_FRAME: (u32, u32) = (90, 90);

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
    fn cycle(&mut self, _: &Data, record: &CycleRecord) -> Result<(), ObserverError> {
        self.cycles.push(*record);
        Ok(())
    }
    fn event(&mut self, t: f64, event: &WalkEvent) -> Result<(), ObserverError> {
        self.events.push((t, *event));
        Ok(())
    }
}

/// A recorded closed-loop walk.
pub struct RecordedWalk {
    pub variant: Variant,
    pub seed: u64,
    /// Plate height amplitude \[m\]: [`AMPLITUDE`], or 0 on flat ground.
    pub amplitude: f64,
    pub plan: GaitPlan,
    pub record: Recorder,
    pub result: WalkResult,
    /// Half-size `[x, y]` of each sole \[m\] ([`sole_half_sizes`] of the walk's model).
    pub soles: Feet<[f64; 2]>,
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
        let steps = self.plan.steps();
        let name = OutcomeName::from(&self.result.outcome);
        match self.result.outcome {
            Outcome::Walked => format!("{name} all {steps} steps"),
            Outcome::Fell { time, reason } => format!(
                "{name} at t = {:.2} s ({}) after {} of {steps} steps",
                time - self.t0(),
                reason.describe(),
                self.result.steps_completed
            ),
            Outcome::Interrupted => name.to_string(),
            Outcome::Diverged { time } => format!("{name} at t = {:.2} s", time - self.t0()),
        }
    }

    /// `f` of every single-support sample on `side`, its y towards the outer edge
    /// ([`outward`]), with a non-finite point after each single support so that each one is a
    /// line of its own.
    fn support_trace(&self, side: Side, f: impl Fn(&SupportSample) -> [f64; 2]) -> Vec<(f64, f64)> {
        let mut points: Vec<(f64, f64)> = Vec::new();
        for c in &self.record.cycles {
            match c.support.filter(|s| s.side == side) {
                Some(s) => points.push(outward(side, f(&s))),
                None if points.last().is_some_and(|p| p.0.is_finite()) => {
                    points.push((f64::NAN, f64::NAN));
                }
                None => {}
            }
        }
        points
    }

    /// Number of single-support intervals: runs of consecutive single-support cycles on one
    /// foot (more than one per step where the load share dips below 90 % for a cycle).
    fn single_supports(&self) -> usize {
        let sides = self.record.cycles.iter().map(|c| c.support.map(|s| s.side));
        sides
            .clone()
            .zip(std::iter::once(None).chain(sides))
            .filter(|(side, before)| side.is_some() && side != before)
            .count()
    }

    fn describe(&self) -> String {
        let ground = if self.amplitude > 0.0 {
            format!("plates ±{:.0} mm, seed {}", self.amplitude * 1e3, self.seed)
        } else {
            "flat ground".to_owned()
        };
        format!(
            "{ground}, {}",
            match self.variant {
                Variant::Tau => "tau adjust",
                Variant::NoTimeShift => "reset without tau adjust",
                Variant::NoTau => "no tau adjust",
                Variant::OpenLoop => "open loop",
            }
        )
    }
}

/// Runs and records one walk of `config` on the plates of `seed` of height amplitude
/// `amplitude` \[m\], or on flat ground with `amplitude = 0`.
fn record_walk_on(
    seed: u64,
    amplitude: f64,
    config: &WalkConfig,
    variant: Variant,
    model: &RobotModel,
) -> Result<RecordedWalk, SimError> {
    let terrain = if amplitude > 0.0 {
        TerrainSpec::Random { seed, amplitude }
    } else {
        TerrainSpec::Flat
    };
    let spec = WalkSpec {
        terrain,
        config: config.clone(),
        variant,
        model: model.clone(),
    };
    let prepared = prepare(&spec)?;
    let soles = sole_half_sizes(&prepared.model, &RobotIndex::new(&prepared.model)?)?;
    let mut record = Recorder::default();
    let result = prepared.run(&mut record, &AtomicBool::new(false))?;
    Ok(RecordedWalk {
        variant,
        seed,
        amplitude,
        plan: GaitPlan::new(config)?,
        record,
        result,
        soles,
    })
}

/// A sole-frame point `p` of `side` with its y towards the sole's outer edge: a left sole's y
/// as it is, a right sole's mirrored.
fn outward(side: Side, p: [f64; 2]) -> (f64, f64) {
    (p[0], side.lateral_sign() * p[1])
}

/// Fig. 15 (and 18): CoM, measured and reference ZMP against time, one panel per axis, dotted
/// lines at the support-phase changes and a red line at a fall. All three signals set each
/// panel's y range: the measured ZMP leaves the reference by centimetres at the touchdowns,
/// and the figure is there to show by how much.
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

/// `fig16_force.png`: `tau - t` against time for the walks `walks` (label, walk), one series
/// each (see the module documentation).
pub fn time_shift_figure(walks: &[(&str, &RecordedWalk)], title: &str) -> Figure {
    let series = walks
        .iter()
        .zip([PALETTE[4], PALETTE[2], PALETTE[1], PALETTE[5]])
        .map(|((label, walk), color)| {
            Series::new(
                format!(
                    "{label}: {}, final shift {:+.3} s, {} resets",
                    walk.ending(),
                    walk.result.time_shift,
                    walk.result.resets
                ),
                color,
                walk.series(|c| c.report.tau)
                    .into_iter()
                    .map(|(t, tau)| (t, tau - t))
                    .collect(),
            )
        })
        .collect();
    Figure {
        title: title.into(),
        x_label: "controller time t [s]".into(),
        panels: vec![Panel {
            y_label: "tau - t [s]".into(),
            series,
        }],
        size: (1400, 700),
        x_margin: 0.0,
    }
}

/// The walks of `fig16_force.png` and `step_durations_force.png`: `config` on flat ground,
/// tau variant, with the sustained force [`FORCE_FIGURE_FORCE`] at the waist through the
/// walk, and Section II.A off, on through `paux`, on through the preview reference and on
/// split between them by `config`'s `auxiliary_share` (the force estimated from the robot's
/// sensors).
fn force_walks(
    config: &WalkConfig,
    model: &RobotModel,
) -> Result<[(String, RecordedWalk); 4], SimError> {
    let mut forced = config.clone();
    forced.external_force.enabled = true;
    forced.external_force.force = FORCE_FIGURE_FORCE;
    forced.external_force.profile.clear();
    forced.external_force.start = 0.0;
    forced.external_force.duration = 0.0;
    let with = |path: CompensationPath| {
        let mut c = forced.clone();
        c.force_compensation.enabled = true;
        c.force_compensation.mode = CompensationMode::Estimated;
        c.force_compensation.path = path;
        c
    };
    let walk = |c: &WalkConfig| record_walk_on(0, 0.0, c, Variant::Tau, model);
    let mut off = forced.clone();
    off.force_compensation.enabled = false;
    Ok([
        ("II.A off".into(), walk(&off)?),
        (
            "II.A estimated, in paux".into(),
            walk(&with(CompensationPath::Auxiliary))?,
        ),
        (
            "II.A estimated, in the preview reference".into(),
            walk(&with(CompensationPath::Reference))?,
        ),
        (
            format!(
                "II.A estimated, split ({} in paux)",
                config.force_compensation.auxiliary_share
            ),
            walk(&with(CompensationPath::Split))?,
        ),
    ])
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
    let steps = walk.plan.steps();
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

/// `zmp_tracking.png`: the measured centre of pressure and the commanded ZMP of every
/// single-support cycle in the stance sole's frame, over the sole outline (see the module
/// documentation).
pub fn zmp_tracking_figure(walk: &RecordedWalk, title: &str) -> Figure {
    let outlines = Side::BOTH
        .into_iter()
        .flat_map(|side| {
            let [hx, hy] = walk.soles[side];
            [
                (-hx, -hy),
                (hx, -hy),
                (hx, hy),
                (-hx, hy),
                (-hx, -hy),
                (f64::NAN, f64::NAN),
            ]
        })
        .collect();
    let trace =
        |label: &str, color: RGBColor, side: Side, f: fn(&SupportSample) -> [f64; 2]| Series {
            width: 1,
            ..Series::new(label, color, walk.support_trace(side, f))
        };
    let mut figure = Figure {
        title: title.into(),
        x_label: "x along the sole, forward [m]".into(),
        panels: vec![Panel {
            y_label: "y across the sole, + towards the outer edge [m]".into(),
            series: vec![
                Series::new("sole outline", RGBColor(90, 90, 90), outlines),
                trace(
                    "measured CoP of the stance foot, left soles",
                    PALETTE[1],
                    Side::Left,
                    |s| s.cop,
                ),
                trace(
                    "measured CoP of the stance foot, right soles (mirrored in y)",
                    RGBColor(23, 190, 207),
                    Side::Right,
                    |s| s.cop,
                ),
                trace(
                    "commanded ZMP pref + paux, left soles",
                    PALETTE[2],
                    Side::Left,
                    |s| s.commanded,
                ),
                trace(
                    "commanded ZMP pref + paux, right soles (mirrored in y)",
                    PALETTE[5],
                    Side::Right,
                    |s| s.commanded,
                ),
            ],
        }],
        size: (SOLE_FIGURE_WIDTH, SOLE_FIGURE_WIDTH),
        x_margin: 0.04,
    };
    // The outline alone gives both ranges, so they always exist.
    if let (Some((x0, x1)), Some((y0, y1))) =
        (plot::x_range(&figure), plot::y_range(&figure.panels[0]))
    {
        let chart_width = f64::from(SOLE_FIGURE_WIDTH - CHART_FRAME.0);
        let height = chart_width * (y1 - y0) / (x1 - x0) + f64::from(CHART_FRAME.1);
        figure.size.1 = height.round().clamp(400.0, 1400.0) as u32;
    }
    figure
}

/// `step_durations.png`: each step's duration in real time, for the walks `walks` (label,
/// walk), with the planned duration (see the module documentation).
pub fn step_durations_figure(walks: &[(&str, &RecordedWalk)], title: &str) -> Figure {
    let p = walks.first().map(|(_, w)| &w.plan);
    let planned = p.map_or(0.0, |p| p.lift_off(2) - p.lift_off(1));
    let steps = p.map_or(0, |p| p.steps());
    let mut series: Vec<Series> = walks
        .iter()
        .zip([PALETTE[4], PALETTE[2], PALETTE[1], PALETTE[5]])
        .map(|((label, walk), color)| {
            let d = &walk.result.tracking.step_durations;
            Series::new(
                format!(
                    "{label}: spread (std) {}",
                    walk.result
                        .tracking
                        .step_duration_std
                        .map_or("-".into(), |s| format!("{:.1} ms", s * 1e3))
                ),
                color,
                d.iter()
                    .enumerate()
                    .map(|(i, d)| ((i + 1) as f64, *d))
                    .collect(),
            )
            .with_mark(Mark::LinePoints)
        })
        .collect();
    series.push(Series {
        width: 1,
        ..Series::new(
            format!("planned ({planned:.2} s)"),
            PALETTE[0],
            vec![(1.0, planned), (steps.max(1) as f64, planned)],
        )
    });
    Figure {
        title: title.into(),
        x_label: "step (single support + double support)".into(),
        panels: vec![Panel {
            y_label: "duration in real time [s]".into(),
            series,
        }],
        size: (1400, 700),
        x_margin: 0.03,
    }
}

/// Millimetres with one decimal, `-` for no value.
fn mm(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{:.1} mm", v * 1e3))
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

/// Runs the command; a signal stops it (see the module doc).
pub fn run(args: &FiguresArgs) -> Result<(), SimError> {
    let args = args.clone();
    signals::run_interruptible(move |work| draw_to_files(&args, work))
}

/// The work of [`run`], its files written through `work`.
fn draw_to_files(args: &FiguresArgs, work: &Work) -> Result<(), SimError> {
    let amplitude = args.amplitude.unwrap_or(AMPLITUDE) + 0.0;
    check_amplitude(amplitude)?;
    let config = args.config.load(args.steps)?;
    let model = args.config.model();
    fsutil::check_dir("--out", &args.out)?;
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

    let tau = record_walk_on(args.seed, amplitude, &config, Variant::Tau, &model)?;
    let baseline = record_walk_on(args.seed, amplitude, &config, Variant::NoTimeShift, &model)?;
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
        "Fig. 18: Walking on uneven floor without tau adjust, eq. (28) ({}): {}",
        baseline.describe(),
        baseline.ending()
    );
    pngs.push(render(
        "fig18.png",
        &time_profile_figure(&baseline, &fig18),
    )?);
    let metrics = &tau.result.tracking;
    let tracking = format!(
        "ZMP tracking in the stance sole ({}): {} single-support intervals ({} cycles), \
         |CoP - (pref + paux)| median {}, p95 {}, CoP within {:.0} cm of the edge {}",
        tau.describe(),
        tau.single_supports(),
        metrics.ss_cycles,
        mm(metrics.ss_zmp_error_median),
        mm(metrics.ss_zmp_error_p95),
        EDGE_MARGIN * 1e2,
        metrics
            .sole_edge_fraction
            .map_or("-".into(), |f| format!("{:.1} %", f * 100.0))
    );
    pngs.push(render(
        "zmp_tracking.png",
        &zmp_tracking_figure(&tau, &tracking),
    )?);
    let mut switched = config.clone();
    switched.support_polygon.enabled = !config.support_polygon.enabled;
    let other = record_walk_on(args.seed, amplitude, &switched, Variant::Tau, &model)?;
    let (with, without) = if config.support_polygon.enabled {
        (&tau, &other)
    } else {
        (&other, &tau)
    };
    let durations = format!(
        "Step durations ({}): with the support polygon's auxiliary ZMP {}, without {}",
        tau.describe(),
        with.ending(),
        without.ending()
    );
    pngs.push(render(
        "step_durations.png",
        &step_durations_figure(
            &[
                ("with the support polygon (Section II.B)", with),
                ("without", without),
            ],
            &durations,
        ),
    )?);

    let forced = force_walks(&config, &model)?;
    let refs: Vec<(&str, &RecordedWalk)> = forced.iter().map(|(l, w)| (l.as_str(), w)).collect();
    let fig16_force = format!(
        "Fig. 16 under a sustained force of {:.0} N forward at the waist ({}, {} steps)",
        FORCE_FIGURE_FORCE[0],
        forced[0].1.describe(),
        forced[0].1.plan.steps()
    );
    pngs.push(render(
        "fig16_force.png",
        &time_shift_figure(&refs, &fig16_force),
    )?);
    let force_durations = format!(
        "Step durations under a sustained force of {:.0} N forward at the waist ({})",
        FORCE_FIGURE_FORCE[0],
        forced[0].1.describe()
    );
    pngs.push(render(
        "step_durations_force.png",
        &step_durations_figure(&refs, &force_durations),
    )?);

    let files: Vec<(&str, &[u8])> = pngs
        .iter()
        .map(|(name, png)| (name.as_str(), png.as_slice()))
        .collect();
    work.commit(|| fsutil::write_files(&args.out, &files))?;
    println!(
        "wrote {} figures to {}; seed {}: with tau adjust {}, without {}",
        pngs.len(),
        args.out.display(),
        args.seed,
        tau.ending(),
        baseline.ending()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::sync::OnceLock;

    use super::*;

    /// The walk of the documentation's closed-loop figures: seed 0, the default 10 steps, tau
    /// adjust.
    fn walk() -> &'static RecordedWalk {
        static WALK: OnceLock<RecordedWalk> = OnceLock::new();
        WALK.get_or_init(|| {
            record_walk_on(
                0,
                AMPLITUDE,
                &WalkConfig::default(),
                Variant::Tau,
                &RobotModel::Embedded,
            )
            .expect("the walk runs")
        })
    }

    /// Every finite point of the data series (not the vertical lines) of `panel` lies in the
    /// panel's y range.
    fn assert_panel_shows_everything(panel: &Panel) {
        let (y0, y1) = plot::y_range(panel).expect("a y range");
        for series in panel
            .series
            .iter()
            .filter(|s| s.mark != Mark::VerticalLines)
        {
            let finite = series
                .points
                .iter()
                .filter(|p| p.0.is_finite() && p.1.is_finite());
            for &(x, y) in finite {
                assert!(
                    (y0..=y1).contains(&y),
                    "{}: ({x}, {y}) outside [{y0}, {y1}] of {}",
                    series.label,
                    panel.y_label
                );
            }
        }
    }

    #[test]
    fn zmp_tracking_shows_the_metrics_single_support_cycles_inside_the_sole() {
        let walk = walk();
        let metrics = &walk.result.tracking;
        let samples: Vec<SupportSample> = walk
            .record
            .cycles
            .iter()
            .filter_map(|c| c.support)
            .collect();
        println!(
            "{} single-support cycles in {} single supports; error median {:?}, p95 {:?}, \
             edge {:?}",
            samples.len(),
            walk.single_supports(),
            metrics.ss_zmp_error_median,
            metrics.ss_zmp_error_p95,
            metrics.sole_edge_fraction
        );
        assert!(samples.len() > 1000, "{} samples", samples.len());
        assert_eq!(samples.len(), metrics.ss_cycles);
        assert!(walk.single_supports() >= walk.plan.steps());
        // The sole-edge fraction of the metrics is the figure's samples near the outline.
        let edge = samples
            .iter()
            .filter(|s| {
                let [hx, hy] = walk.soles[s.side];
                (hx - s.cop[0].abs()).min(hy - s.cop[1].abs()) < EDGE_MARGIN
            })
            .count();
        assert_eq!(
            Some(edge as f64 / samples.len() as f64),
            metrics.sole_edge_fraction
        );
        // A centre of pressure of the sole's contacts lies on the sole (1 mm for the tilt).
        for s in &samples {
            let [hx, hy] = walk.soles[s.side];
            assert!(
                s.cop[0].abs() <= hx + 1e-3 && s.cop[1].abs() <= hy + 1e-3,
                "{s:?} off the sole {hx} x {hy}"
            );
        }

        let figure = zmp_tracking_figure(walk, "test");
        let panel = &figure.panels[0];
        let finite = |label: &str| -> usize {
            panel
                .series
                .iter()
                .filter(|s| s.label.starts_with(label))
                .map(|s| s.points.iter().filter(|p| p.0.is_finite()).count())
                .sum()
        };
        assert_eq!(finite("measured CoP"), metrics.ss_cycles);
        assert_eq!(finite("commanded ZMP"), metrics.ss_cycles);
        assert_panel_shows_everything(panel);
        // Mirrored: the outer edge is +y on both feet.
        let left_out = samples
            .iter()
            .find(|s| s.side == Side::Left && s.cop[1] > 0.0)
            .expect("a left sample with the CoP on the outer half");
        assert!(outward(Side::Left, left_out.cop).1 > 0.0);
        assert!(outward(Side::Right, [0.0, -0.01]).1 > 0.0);
        assert_eq!(&plot::render_png(&figure).expect("renders")[1..4], b"PNG");
    }

    #[test]
    fn fig15_panels_show_every_plotted_value() {
        let walk = walk();
        let figure = time_profile_figure(walk, "test");
        for panel in &figure.panels {
            assert_panel_shows_everything(panel);
        }
        // Not vacuous: the measured ZMP goes farther sideways than the reference (which is
        // what used to leave the lateral panel).
        let lateral = &figure.panels[1];
        let reach = |label: &str| {
            lateral
                .series
                .iter()
                .filter(|s| s.label.starts_with(label))
                .flat_map(|s| s.points.iter().map(|p| p.1.abs()))
                .filter(|v| v.is_finite())
                .fold(0.0, f64::max)
        };
        assert!(
            reach("measured ZMP") > reach("reference ZMP") + 0.01,
            "measured {} reference {}",
            reach("measured ZMP"),
            reach("reference ZMP")
        );
    }
}
