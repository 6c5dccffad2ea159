//! Virtual time (Section V.B): the preview input as a function of `tau` (eq. 25) and the search
//! for the shifted virtual time that keeps `u` continuous at a reset (eq. 28).
//!
//! When the track is sampled at the controller's `dt`, `pref(tau + j dt)` interpolates between
//! samples `m + j` and `m + j + 1` with the *same* fraction for every `j` (`m = floor(tau/dt)`),
//! so `gp(tau) = W(m) + alpha (W(m+1) - W(m))` with the window sums
//! `W(m) = sum_j f_j pref[m + j]`: `gp` is exactly linear between grid points `m dt`. This gives
//! a fast evaluation and exact roots by linear interpolation between grid points.
//!
//! The sum of eq. (25) stops at the horizon `N`; the preview input adds the gains beyond it,
//! `f_tail = f_{N+1} + f_{N+2} + ...` ([`PreviewGains::f_tail`]), on the last previewed value
//! `pref(tau + N dt)`, i.e. the infinite preview of a reference that stays where the horizon
//! ends. Without that remainder the pattern is not the same wherever the walk is: it settles at
//! 99.25 % of a constant reference (`N = 320`), so its CoM falls behind the footsteps by 0.75 %
//! of the distance walked.

use crate::preview::PreviewGains;
use crate::reference::ReferenceTrack;

/// `gp(tau) = sum_{j=1..N} f_j pref(tau + j dt) + f_tail pref(tau + N dt)`: eq. (25) with the
/// remainder of the infinite preview (see the module doc); for `tau = k dt` this is `u^ref[k]`
/// of eq. (12) with the same remainder. Allocation-free.
pub fn preview_input(gains: &PreviewGains, track: &ReferenceTrack, tau: f64) -> f64 {
    let dt = gains.params().dt;
    if track.dt() == dt {
        let pos = tau / dt;
        let m = pos.floor();
        let alpha = pos - m;
        let m = clamp_index(m, gains, track);
        let w0 = window_sum(gains, track, m);
        if alpha == 0.0 {
            w0
        } else {
            w0 + alpha * (window_sum(gains, track, m + 1) - w0)
        }
    } else {
        let n = gains.f().len();
        gains
            .f()
            .iter()
            .enumerate()
            .map(|(j, fj)| fj * track.value(tau + (j + 1) as f64 * dt))
            .sum::<f64>()
            + gains.f_tail() * track.value(tau + n as f64 * dt)
    }
}

/// Grid index `m` as an integer, clamped to where the window sum can still change.
fn clamp_index(m: f64, gains: &PreviewGains, track: &ReferenceTrack) -> i64 {
    let lo = -(gains.f().len() as f64) - 2.0;
    let hi = track.samples().len() as f64 + 1.0;
    if m.is_nan() {
        0
    } else {
        m.clamp(lo, hi) as i64
    }
}

/// `W(m) = sum_{j=1..N} f_j S(m + j) + f_tail S(m + N)` with `S(i) = pref[clamp(i, 0, n - 1)]`.
fn window_sum(gains: &PreviewGains, track: &ReferenceTrack, m: i64) -> f64 {
    let f = gains.f();
    let prefix = gains.f_prefix();
    let s = track.samples();
    let n_f = f.len() as i64;
    let last = s.len() as i64 - 1;
    // j in 1..=jl: index <= 0 (first sample); j in jh..=N: index >= last (last sample).
    let jl = (-m).clamp(0, n_f);
    let jh = (last - m).clamp(jl + 1, n_f + 1);
    let mut sum = 0.0;
    if jl > 0 {
        sum += s[0] * prefix[jl as usize];
    }
    if jh <= n_f {
        sum += s[last as usize] * (prefix[n_f as usize] - prefix[jh as usize - 1]);
    }
    // Middle: j in jl+1 ..= jh-1, sample index m + j in 1..last-1 (or 0/last at the edges).
    let j0 = (jl + 1) as usize;
    let j1 = (jh - 1) as usize;
    if j1 >= j0 {
        let fs = &f[j0 - 1..j1];
        let start = (m + j0 as i64) as usize;
        let ss = &s[start..start + fs.len()];
        sum += dot(fs, ss);
    }
    sum + gains.f_tail() * s[(m + n_f).clamp(0, last) as usize]
}

/// Dot product with four independent accumulators (deterministic order).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        acc[0] += x[0] * y[0];
        acc[1] += x[1] * y[1];
        acc[2] += x[2] * y[2];
        acc[3] += x[3] * y[3];
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// Largest search window of eq. (28), forward or backward \[s\]: the search costs one preview
/// sum per sample of the window.
pub const MAX_TAU_WINDOW: f64 = 5.0;

/// Search for the virtual time of eq. (28) over `[tau - backward, tau + window]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TauSearch {
    /// Length of the searched interval after `tau` \[s\].
    pub window: f64,
    /// Length of the searched interval before `tau` \[s\]; 0 (the paper's setting): virtual time
    /// never runs backwards.
    pub backward: f64,
}

/// Result of [`TauSearch::find`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TauOutcome {
    /// `gp(tau*) = target` at this `tau*`, the root nearest `tau + dt`.
    Found(f64),
    /// No root in the window; the caller keeps `tau + dt` and counts the failure.
    NoRoot,
}

/// Maximum bisection steps when the track's `dt` differs from the controller's.
const MAX_BISECTIONS: usize = 200;

impl TauSearch {
    /// Finds `tau*` in `[tau - backward, tau + window]` with `gp(tau*) = target` (eq. 28), the root nearest
    /// `tau + dt`. Allocation-free.
    ///
    /// `gp` is evaluated at the grid points `m dt_track` inside the window and at its ends. With
    /// the track at the controller's `dt`, `gp` is linear between them and the root of each
    /// bracketing segment is exact; otherwise the segment root is refined by bisection. The scan
    /// stops as soon as no unvisited segment can hold a nearer root.
    pub fn find(
        &self,
        gains: &PreviewGains,
        track: &ReferenceTrack,
        tau: f64,
        target: f64,
    ) -> TauOutcome {
        let dt = gains.params().dt;
        let h = track.dt();
        let start = tau - self.backward;
        let end = tau + self.window;
        if !(start.is_finite()
            && end.is_finite()
            && self.window >= 0.0
            && self.backward >= 0.0
            && target.is_finite())
        {
            return TauOutcome::NoRoot;
        }
        let exact = h == dt;
        let aim = tau + dt;
        let eval_grid = |m: i64| -> f64 {
            if exact {
                window_sum(gains, track, clamp_index(m as f64, gains, track)) - target
            } else {
                preview_input(gains, track, m as f64 * h) - target
            }
        };
        let eval = |t: f64| preview_input(gains, track, t) - target;

        let mut best: Option<(f64, f64)> = None; // (root, distance to aim)
        let mut a = start;
        let mut ha = eval(start);
        let mut m = (start / h).floor() as i64 + 1;
        loop {
            let grid = m as f64 * h;
            let (b, hb) = if grid < end {
                (grid, eval_grid(m))
            } else {
                (end, eval(end))
            };
            if b > a || (b == a && ha == 0.0) {
                if let Some(root) = segment_root(a, ha, b, hb, aim, exact, &eval) {
                    let d = (root - aim).abs();
                    if best.is_none_or(|(_, bd)| d < bd) {
                        best = Some((root, d));
                    }
                }
            }
            if b >= end {
                break;
            }
            if let Some((_, bd)) = best {
                if b - aim > bd {
                    break;
                }
            }
            a = b;
            ha = hb;
            m += 1;
        }
        match best {
            Some((root, _)) => TauOutcome::Found(root),
            None => TauOutcome::NoRoot,
        }
    }
}

/// The root of `h` on `[a, b]` nearest `aim`, given `h(a)`, `h(b)`; `None` without a sign change.
fn segment_root(
    a: f64,
    ha: f64,
    b: f64,
    hb: f64,
    aim: f64,
    exact: bool,
    eval: &impl Fn(f64) -> f64,
) -> Option<f64> {
    if ha == 0.0 && hb == 0.0 {
        return Some(aim.clamp(a, b));
    }
    if ha == 0.0 {
        return Some(a);
    }
    if hb == 0.0 {
        return Some(b);
    }
    if (ha < 0.0) == (hb < 0.0) {
        return None;
    }
    if exact {
        let root = a + (b - a) * (ha / (ha - hb));
        return Some(root.clamp(a, b));
    }
    let (mut lo, mut hlo, mut hi) = (a, ha, b);
    for _ in 0..MAX_BISECTIONS {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        let hm = eval(mid);
        if hm == 0.0 {
            return Some(mid);
        }
        if (hm < 0.0) == (hlo < 0.0) {
            lo = mid;
            hlo = hm;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

impl TauSearch {
    /// The `tau` in `[tau - backward, tau + window]` that minimises the sum of squared
    /// residuals of eq. (28) over `N` tracks, `sum_i (gp_i(t) - targets[i])^2`, and those
    /// residuals `gp_i(t) - targets[i]`. Of equal minima, the one nearest `tau + dt`.
    /// Allocation-free.
    ///
    /// With one track this is the `tau*` that leaves the smallest jump of `u` when eq. (28) has
    /// no root; with the two axes of a walk it is one `tau*` for both (the least-squares
    /// compromise of their eq. 28). `gp` is evaluated at the grid points of the window and
    /// at its ends and minimised exactly on each segment as the linear function it is with
    /// the track at the controller's `dt` (otherwise as its linear interpolation). `None` for
    /// a non-finite window or target.
    pub fn least_squares<const N: usize>(
        &self,
        gains: &PreviewGains,
        tracks: [&ReferenceTrack; N],
        tau: f64,
        targets: [f64; N],
    ) -> Option<(f64, [f64; N])> {
        let dt = gains.params().dt;
        let start = tau - self.backward;
        let end = tau + self.window;
        if N == 0
            || !(start.is_finite()
                && end.is_finite()
                && self.window >= 0.0
                && self.backward >= 0.0
                && targets.iter().all(|t| t.is_finite()))
        {
            return None;
        }
        // The finest grid of the tracks (in a walk both share the controller's dt).
        let h = tracks.iter().map(|t| t.dt()).fold(f64::INFINITY, f64::min);
        let aim = tau + dt;
        let residuals = |t: f64| -> [f64; N] {
            std::array::from_fn(|i| preview_input(gains, tracks[i], t) - targets[i])
        };
        let cost = |r: &[f64; N]| r.iter().map(|v| v * v).sum::<f64>();
        let mut a = start;
        let mut ra = residuals(start);
        let mut best_t = start;
        let mut best_c = cost(&ra);
        let mut consider = |t: f64, r: [f64; N]| {
            let c = cost(&r);
            if c < best_c || (c == best_c && (t - aim).abs() < (best_t - aim).abs()) {
                best_t = t;
                best_c = c;
            }
        };
        let mut m = (start / h).floor() as i64 + 1;
        loop {
            let grid = m as f64 * h;
            let b = if grid < end { grid } else { end };
            let rb = residuals(b);
            if b > a {
                // On [a, b]: r_i(s) = ra_i + s (rb_i - ra_i), s in [0, 1].
                let (mut num, mut den) = (0.0, 0.0);
                for i in 0..N {
                    let d = rb[i] - ra[i];
                    num -= ra[i] * d;
                    den += d * d;
                }
                if den > 0.0 {
                    let s = (num / den).clamp(0.0, 1.0);
                    if s > 0.0 && s < 1.0 {
                        let t = a + s * (b - a);
                        let r: [f64; N] = std::array::from_fn(|i| ra[i] + s * (rb[i] - ra[i]));
                        consider(t, r);
                    }
                }
                consider(b, rb);
            }
            if b >= end {
                break;
            }
            a = b;
            ra = rb;
            m += 1;
        }
        Some((best_t, residuals(best_t)))
    }
}
