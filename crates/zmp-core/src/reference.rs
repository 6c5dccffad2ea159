//! Reference ZMP: the step plan of the offline runs and its sampled track (docs/method.md#reference-zmp-of-a-walk).

use crate::error::{finite, invalid, non_negative, positive, ZmpError};

/// Sagittal reference ZMP of a straight walk as a piecewise-linear function of time.
///
/// `p = 0` before `start`; for step `i = 1..steps`, single support of length `single_support`
/// at `(i - 1) L`, then double support of length `double_support` moving linearly to `i L`;
/// after the last double support `p = steps L`. Fig. 5: two steps of 0.3 m, 0.7 s + 0.1 s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepPlan {
    /// Time of the first single support \[s\].
    pub start: f64,
    /// Single-support duration \[s\].
    pub single_support: f64,
    /// Double-support duration \[s\].
    pub double_support: f64,
    /// Step length `L` \[m\].
    pub step_length: f64,
    /// Number of steps.
    pub steps: usize,
}

impl StepPlan {
    /// Reference ZMP `pref(t)` of the plan.
    pub fn sagittal(&self, t: f64) -> f64 {
        let period = self.single_support + self.double_support;
        let last = self.steps as f64 * self.step_length;
        if t < self.start {
            return 0.0;
        }
        if t >= self.planned_finish_time() {
            return last;
        }
        let rel = t - self.start;
        let i = ((rel / period).floor().max(0.0) as usize).min(self.steps.saturating_sub(1));
        let phase = rel - i as f64 * period;
        let base = i as f64 * self.step_length;
        if phase < self.single_support || self.double_support <= 0.0 {
            base
        } else {
            let frac = ((phase - self.single_support) / self.double_support).min(1.0);
            base + self.step_length * frac
        }
    }

    /// End of the last double support, `start + steps (ss + ds)`.
    pub fn planned_finish_time(&self) -> f64 {
        self.start + self.steps as f64 * (self.single_support + self.double_support)
    }

    /// Checks the plan: finite times `>= 0`, a positive step period, a finite step length.
    pub fn validate(&self) -> Result<(), ZmpError> {
        non_negative("plan.start", self.start)?;
        non_negative("plan.single_support", self.single_support)?;
        non_negative("plan.double_support", self.double_support)?;
        finite("plan.step_length", self.step_length)?;
        if self.single_support + self.double_support <= 0.0 {
            return Err(invalid(
                "plan.single_support",
                "single + double support must be > 0",
            ));
        }
        Ok(())
    }
}

/// A reference ZMP sampled at `dt` from `t = 0`: linear interpolation between samples, held
/// constant before the first and after the last sample (eq. 25 evaluates it between samples).
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceTrack {
    dt: f64,
    samples: Vec<f64>,
}

impl ReferenceTrack {
    /// A track from `samples[k] = pref(k dt)`; needs `dt > 0`, at least one sample, all finite.
    pub fn from_samples(dt: f64, samples: Vec<f64>) -> Result<Self, ZmpError> {
        positive("track.dt", dt)?;
        if samples.is_empty() {
            return Err(invalid("track.samples", "needs at least one sample"));
        }
        if let Some(bad) = samples.iter().position(|v| !v.is_finite()) {
            return Err(ZmpError::NonFinite {
                what: "reference sample",
                t: Some(bad as f64 * dt),
            });
        }
        Ok(Self { dt, samples })
    }

    /// Samples `f(k dt)` for `k = 0..=ceil(duration / dt)`, i.e. covering `[0, duration]`.
    /// The caller passes the whole span it will query (run length plus the preview horizon).
    pub fn from_fn(dt: f64, duration: f64, f: impl Fn(f64) -> f64) -> Result<Self, ZmpError> {
        positive("track.dt", dt)?;
        non_negative("track.duration", duration)?;
        let count = (duration / dt - 1e-9).ceil().max(0.0) as usize + 1;
        let samples = (0..count).map(|k| f(k as f64 * dt)).collect();
        Self::from_samples(dt, samples)
    }

    /// `pref(tau)`, linearly interpolated; allocation-free.
    pub fn value(&self, tau: f64) -> f64 {
        let last = self.samples.len() - 1;
        let pos = tau / self.dt;
        if pos.is_nan() || pos <= 0.0 {
            return self.samples[0];
        }
        let i = pos.floor();
        if i >= last as f64 {
            return self.samples[last];
        }
        let i_usize = i as usize;
        let alpha = pos - i;
        let (s0, s1) = (self.samples[i_usize], self.samples[i_usize + 1]);
        s0 + alpha * (s1 - s0)
    }

    /// Replaces the samples from index `from` on by `f(k dt)` for `k = from..count` (the
    /// track then holds `f((count - 1) dt)` after it): an online re-plan of the reference
    /// beyond what is already committed. Allocation-free while `count` is within the capacity
    /// the track was built with (a track built by [`ReferenceTrack::from_fn`] has exactly its
    /// length); `count` is cut to that capacity and kept above `from`, and `from` to at least 1
    /// sample. A non-finite value of `f` is held at the sample before it.
    pub fn rewrite_from(&mut self, from: usize, count: usize, mut f: impl FnMut(f64) -> f64) {
        let from = from.clamp(1, self.samples.len());
        let count = count.min(self.samples.capacity()).max(from);
        self.samples.truncate(from);
        for k in from..count {
            let v = f(k as f64 * self.dt);
            let held = self.samples[k - 1];
            self.samples.push(if v.is_finite() { v } else { held });
        }
    }

    /// [`ReferenceTrack::rewrite_from`], returning the first sample whose value changed (a
    /// sample past the old end compared with the value held there, and the samples cut off
    /// with the one held after the new end), `None` if none did. Allocation-free within the
    /// capacity, like [`ReferenceTrack::rewrite_from`].
    pub fn rewrite_changed(
        &mut self,
        from: usize,
        count: usize,
        mut f: impl FnMut(f64) -> f64,
    ) -> Option<usize> {
        let from = from.clamp(1, self.samples.len());
        let count = count.min(self.samples.capacity()).max(from);
        let old_len = self.samples.len();
        let held = self.samples[old_len - 1];
        let mut first = None;
        for k in from..count {
            let v = f(k as f64 * self.dt);
            let v = if v.is_finite() {
                v
            } else {
                self.samples[k - 1]
            };
            let old = self.samples.get(k).copied().unwrap_or(held);
            if v.to_bits() != old.to_bits() && first.is_none() {
                first = Some(k);
            }
            match self.samples.get_mut(k) {
                Some(s) => *s = v,
                None => self.samples.push(v),
            }
        }
        if count < old_len {
            let last = self.samples[count - 1];
            if first.is_none()
                && self.samples[count..]
                    .iter()
                    .any(|s| s.to_bits() != last.to_bits())
            {
                first = Some(count);
            }
            self.samples.truncate(count);
        }
        first
    }

    /// Sets sample `k` to `v`; nothing for `k` past the last sample or a non-finite `v`.
    /// Allocation-free.
    pub fn set_sample(&mut self, k: usize, v: f64) {
        if let (Some(s), true) = (self.samples.get_mut(k), v.is_finite()) {
            *s = v;
        }
    }

    /// The value held after the last sample.
    pub fn final_value(&self) -> f64 {
        self.samples[self.samples.len() - 1]
    }

    /// Sampling time of the track.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The samples `pref(k dt)`.
    pub fn samples(&self) -> &[f64] {
        &self.samples
    }
}
