//! When each step of a walk began, in controller time: the lift-off of every swing, and the
//! virtual time's lead over the controller's clock (`tau - t`) then. With eq. (28) the walk
//! changes its speed (Section V), and the step durations show it: each is nominally
//! `plan.single_support + plan.double_support`.

use serde::Serialize;

use crate::control::controller::CycleReport;
use crate::control::gait::Phase;

/// The step timing of a walk, for the summary.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct StepTiming {
    /// Controller time from the lift-off of swing `i + 1` to that of swing `i + 2` [s], for the
    /// swings that lifted off.
    pub step_durations: Vec<f64>,
    /// `tau - t` at the lift-off of swing `i + 1` [s].
    pub step_time_shifts: Vec<f64>,
}

/// Records the lift-offs of a walk. Allocation-free after construction.
#[derive(Debug, Clone)]
pub struct StepTimes {
    /// `(t, tau - t)` at each lift-off, in swing order.
    liftoffs: Vec<(f64, f64)>,
}

impl StepTimes {
    /// For a plan of `steps` swings.
    pub fn new(steps: usize) -> StepTimes {
        StepTimes {
            liftoffs: Vec::with_capacity(steps),
        }
    }

    /// Takes one control cycle: `t_next` is the controller time its targets are for (the
    /// time of `report.tau_next`).
    pub fn record(&mut self, t_next: f64, report: &CycleReport) {
        if let Phase::Single { step, .. } = report.phase {
            // A swing not seen yet (a jump of virtual time never skips a whole single
            // support, but every swing gets its entry regardless).
            while self.liftoffs.len() < step && self.liftoffs.len() < self.liftoffs.capacity() {
                self.liftoffs.push((t_next, report.tau_next - t_next));
            }
        }
    }

    /// The durations between lift-offs and the time shifts at them.
    pub fn finish(&self) -> StepTiming {
        StepTiming {
            step_durations: self.liftoffs.windows(2).map(|w| w[1].0 - w[0].0).collect(),
            step_time_shifts: self.liftoffs.iter().map(|l| l.1).collect(),
        }
    }
}
