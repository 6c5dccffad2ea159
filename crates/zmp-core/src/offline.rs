//! Offline one-axis runs of the pattern generator (Figs. 5, 7, 9, 10, 12, 13): the reference
//! of a [`StepPlan`], an auxiliary ZMP signal and one of the inverse-system variants.

use crate::cart::CartState;
use crate::error::{finite, invalid, positive, ZmpError};
use crate::generator::AxisGenerator;
use crate::inverse::InverseSystem;
use crate::params::PreviewParams;
use crate::preview::PreviewGains;
use crate::reference::{ReferenceTrack, StepPlan};
use crate::virtual_time::{preview_input, TauOutcome, TauSearch, MAX_TAU_WINDOW};

/// Largest number of samples of an offline run (`duration / dt`): memory and time grow with
/// it (about 330 bytes and, at the paper's horizon, 4 us per sample).
pub const MAX_SAMPLES: usize = 1_000_000;

/// Time after the end of the auxiliary ZMP from which the ZMP error is measured \[s\].
pub const ERROR_SETTLING: f64 = 0.05;

/// Auxiliary ZMP `paux(t)` applied in an offline run, active on `[start, end)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AuxSignal {
    /// No auxiliary ZMP.
    None,
    /// A constant `magnitude` (Fig. 7, 9a, 10, 12: -0.05 m on [1.0, 1.3)).
    Step {
        /// Start of the signal \[s\].
        start: f64,
        /// End of the signal (exclusive) \[s\].
        end: f64,
        /// Value \[m\].
        magnitude: f64,
    },
    /// `amplitude * sin(frequency * t)` (Fig. 9b: 0.05 sin(50 t) on [1.0, 1.3)).
    Sine {
        /// Start of the signal \[s\].
        start: f64,
        /// End of the signal (exclusive) \[s\].
        end: f64,
        /// Amplitude \[m\].
        amplitude: f64,
        /// Angular frequency [rad/s].
        frequency: f64,
    },
}

impl AuxSignal {
    /// `paux(t)`.
    pub fn value(&self, t: f64) -> f64 {
        match *self {
            AuxSignal::None => 0.0,
            AuxSignal::Step {
                start,
                end,
                magnitude,
            } => {
                if t >= start && t < end {
                    magnitude
                } else {
                    0.0
                }
            }
            AuxSignal::Sine {
                start,
                end,
                amplitude,
                frequency,
            } => {
                if t >= start && t < end {
                    amplitude * (frequency * t).sin()
                } else {
                    0.0
                }
            }
        }
    }

    /// End of the active interval, if any.
    pub fn end(&self) -> Option<f64> {
        match *self {
            AuxSignal::None => None,
            AuxSignal::Step { end, .. } | AuxSignal::Sine { end, .. } => Some(end),
        }
    }

    /// Checks that every number is finite and `start <= end`.
    pub fn validate(&self) -> Result<(), ZmpError> {
        let (start, end) = match *self {
            AuxSignal::None => return Ok(()),
            AuxSignal::Step {
                start,
                end,
                magnitude,
            } => {
                finite("aux.magnitude", magnitude)?;
                (start, end)
            }
            AuxSignal::Sine {
                start,
                end,
                amplitude,
                frequency,
            } => {
                finite("aux.amplitude", amplitude)?;
                finite("aux.frequency", frequency)?;
                (start, end)
            }
        };
        finite("aux.start", start)?;
        finite("aux.end", end)?;
        if end < start {
            return Err(invalid(
                "aux.end",
                format!("must be >= start ({start}), got {end}"),
            ));
        }
        Ok(())
    }
}

/// Which inverse system turns `paux` into `uaux` (Sections IV-V).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InverseMode {
    /// No inverse system: `uaux = 0` (Fig. 5).
    None,
    /// Plain inverse of eq. (22), unstable (Fig. 7).
    Plain,
    /// Inverse stabilised by pole assignment, eq. (23) (Fig. 9).
    Stabilized {
        /// Poles of `A1 + b1 Kinv`.
        poles: [f64; 3],
    },
    /// Plain (or stabilised, with `poles`) inverse reset by eq. (24) at the first sample
    /// `t >= reset_at` (Fig. 10).
    Reset {
        /// Time of the reset \[s\].
        reset_at: f64,
        /// Poles of the stabilised inverse before the reset (`None`: plain inverse).
        poles: Option<[f64; 3]>,
    },
    /// As [`InverseMode::Reset`], and the virtual time of the reset sample is chosen by eq. (28)
    /// so that `u` stays continuous, searched over `window` seconds (Fig. 12, 13).
    Tau {
        /// Time of the reset \[s\].
        reset_at: f64,
        /// Poles of the stabilised inverse before the reset (`None`: plain inverse).
        poles: Option<[f64; 3]>,
        /// Forward search window for `tau*` \[s\].
        window: f64,
    },
}

/// An offline run: controller parameters, the plan, its length and the auxiliary ZMP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OfflineConfig {
    /// Preview control parameters.
    pub params: PreviewParams,
    /// The reference ZMP's step plan.
    pub plan: StepPlan,
    /// Simulated time \[s\]; samples at `k dt` for `k dt <= duration`.
    pub duration: f64,
    /// The auxiliary ZMP.
    pub aux: AuxSignal,
    /// How the auxiliary ZMP is realised.
    pub inverse: InverseMode,
}

/// One sample `k` of an offline run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Wall time `k dt`.
    pub t: f64,
    /// Virtual time `tau[k]`.
    pub tau: f64,
    /// `pref(tau[k])`.
    pub pref: f64,
    /// `paux[k]`.
    pub paux: f64,
    /// Generated ZMP `p[k] = c s[k]`.
    pub p: f64,
    /// CoM position `x[k]`.
    pub com: f64,
    /// `uref[k] = gp(tau[k])` (eq. 25).
    pub uref: f64,
    /// `uaux[k]` from the inverse system.
    pub uaux: f64,
}

/// Samples and summary numbers of an offline run. With the `serde` feature it serialises as
/// its summary numbers, without the samples.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct OfflineRun {
    /// One sample per control period.
    #[cfg_attr(feature = "serde", serde(skip))]
    pub samples: Vec<Sample>,
    /// End of the plan's last double support.
    pub planned_finish_time: f64,
    /// First sample time at which `pref(tau)` reaches its final value.
    pub finish_time: Option<f64>,
    /// `planned_finish_time - finish_time` (positive: finished early).
    pub time_shift: Option<f64>,
    /// `max |x[k]|`.
    pub max_abs_com: f64,
    /// `max |p[k] - pref(tau[k]) - paux[k-1]|` over `t >= aux end + 0.05 s` (whole run without
    /// an auxiliary ZMP).
    pub max_zmp_error_after: f64,
    /// Number of resets of the inverse system (eq. 24).
    pub resets: usize,
    /// Resets at which eq. (28) had no root in the window (then `tau` advanced by `dt`).
    pub tau_adjust_failures: usize,
}

/// Runs one axis of the pattern generator offline.
///
/// At each sample `k`: reset the inverse system if this is the first sample with
/// `t >= reset_at`; `uref[k] = gp(tau[k])`; `uaux[k]` from the inverse system fed `paux[k]`;
/// `s[k+1] = A s[k] + b (uref[k] + uaux[k])`. In [`InverseMode::Tau`], when sample `k + 1` is
/// the reset sample, `tau[k+1]` solves `gp(tau[k+1]) = uref[k] + uaux[k]` (eq. 27-28);
/// otherwise `tau[k+1] = tau[k] + dt` (eq. 26).
///
/// With tau adjust the ZMP cannot jump back from `pref + paux` at the reset (`u` is continuous
/// and `p[k+1] - c A s[k] = c b u[k]`), so the error after the reset is a transient of a few
/// centimetres that decays with the closed loop's `exp(-w dt)` poles (Fig. 12 run: 4.5 cm at the
/// reset, back to the nominal ~5 mm about a second later).
///
/// The plain inverse legitimately diverges (Fig. 7): large numbers are recorded, and an error
/// is returned only if a value becomes non-finite.
pub fn run(cfg: &OfflineConfig) -> Result<OfflineRun, ZmpError> {
    let gains = PreviewGains::new(&cfg.params)?;
    cfg.plan.validate()?;
    positive("duration", cfg.duration)?;
    cfg.aux.validate()?;
    let dt = cfg.params.dt;
    if cfg.duration / dt > MAX_SAMPLES as f64 {
        return Err(invalid(
            "duration",
            format!(
                "{} s at dt = {dt} s is more than {MAX_SAMPLES} samples",
                cfg.duration
            ),
        ));
    }

    let (poles, reset_at, search) = match cfg.inverse {
        InverseMode::None | InverseMode::Plain => (None, None, None),
        InverseMode::Stabilized { poles } => (Some(poles), None, None),
        InverseMode::Reset { reset_at, poles } => {
            (poles, Some(finite("inverse.reset_at", reset_at)?), None)
        }
        InverseMode::Tau {
            reset_at,
            poles,
            window,
        } => (
            poles,
            Some(finite("inverse.reset_at", reset_at)?),
            Some(TauSearch {
                window: window_in_range(window)?,
                backward: 0.0,
            }),
        ),
    };
    let mut inverse = match (cfg.inverse, poles) {
        (InverseMode::None, _) => None,
        (_, Some(poles)) => Some(InverseSystem::stabilized(&gains, poles)?),
        (_, None) => Some(InverseSystem::plain(&gains)),
    };

    let window = search.map_or(0.0, |s| s.window);
    let span = cfg.duration + (cfg.params.horizon as f64 + 2.0) * dt + window;
    let plan = cfg.plan;
    let plan_end = plan.planned_finish_time();
    if plan_end.is_nan() || plan_end > span {
        // The track would end before the plan does, and its final value would not be the
        // plan's: the finish time would be wrong.
        return Err(invalid(
            "duration",
            format!(
                "the plan ends at {plan_end} s, after the {span} s of reference the run \
                 previews (duration + horizon + window)"
            ),
        ));
    }
    let track = ReferenceTrack::from_fn(dt, span, |t| plan.sagittal(t))?;
    let final_value = track.final_value();
    let p0 = track.value(0.0);
    let mut generator = AxisGenerator::new(
        &gains,
        CartState {
            x: p0,
            xd: 0.0,
            p: p0,
        },
    );

    let count = (cfg.duration / dt + 1e-9).floor() as usize + 1;
    let error_from = cfg
        .aux
        .end()
        .map_or(f64::NEG_INFINITY, |e| e + ERROR_SETTLING);
    let mut samples = Vec::with_capacity(count);
    let mut finish_time = None;
    let mut max_abs_com: f64 = 0.0;
    let mut max_zmp_error_after: f64 = 0.0;
    let mut resets = 0;
    let mut tau_adjust_failures = 0;
    let mut reset_done = false;
    // tau[k] = tau_anchor + (k - k_anchor) dt between resets, free of accumulated rounding.
    let (mut tau_anchor, mut k_anchor) = (0.0, 0usize);
    let mut prev_paux = 0.0;

    for k in 0..count {
        let t = k as f64 * dt;
        let tau = tau_anchor + (k - k_anchor) as f64 * dt;
        if let (Some(r), Some(inv)) = (reset_at, inverse.as_mut()) {
            if !reset_done && t >= r {
                inv.reset();
                resets += 1;
                reset_done = true;
            }
        }
        let pref = track.value(tau);
        let paux = cfg.aux.value(t);
        let uref = preview_input(&gains, &track, tau);
        let uaux = inverse.as_mut().map_or(0.0, |inv| inv.step(paux));
        let s = generator.state();
        for (what, v) in [
            ("CoM position", s.x),
            ("CoM velocity", s.xd),
            ("ZMP", s.p),
            ("uref", uref),
            ("uaux", uaux),
        ] {
            if !v.is_finite() {
                return Err(ZmpError::NonFinite { what, t: Some(t) });
            }
        }
        samples.push(Sample {
            t,
            tau,
            pref,
            paux,
            p: s.p,
            com: s.x,
            uref,
            uaux,
        });
        max_abs_com = max_abs_com.max(s.x.abs());
        if t >= error_from {
            max_zmp_error_after = max_zmp_error_after.max((s.p - pref - prev_paux).abs());
        }
        if finish_time.is_none() && (pref - final_value).abs() <= 1e-9 * final_value.abs().max(1.0)
        {
            finish_time = Some(t);
        }
        let u = uref + uaux;
        generator.step(u);
        prev_paux = paux;

        let next_t = (k + 1) as f64 * dt;
        if let (Some(search), Some(r)) = (search, reset_at) {
            if !reset_done && next_t >= r {
                match search.find(&gains, &track, tau, u) {
                    TauOutcome::Found(tau_star) => {
                        tau_anchor = tau_star;
                        k_anchor = k + 1;
                    }
                    TauOutcome::NoRoot => tau_adjust_failures += 1,
                }
            }
        }
    }
    let planned_finish_time = cfg.plan.planned_finish_time();
    Ok(OfflineRun {
        samples,
        planned_finish_time,
        finish_time,
        time_shift: finish_time.map(|f| planned_finish_time - f),
        max_abs_com,
        max_zmp_error_after,
        resets,
        tau_adjust_failures,
    })
}

/// The tau search window: finite, `> 0` and at most [`MAX_TAU_WINDOW`].
fn window_in_range(window: f64) -> Result<f64, ZmpError> {
    positive("inverse.window", window)?;
    if window > MAX_TAU_WINDOW {
        return Err(invalid(
            "inverse.window",
            format!("must be at most {MAX_TAU_WINDOW} s, got {window}"),
        ));
    }
    Ok(window)
}
