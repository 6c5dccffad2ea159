//! Velocity commands from a live viewer: Foxglove's Teleop panel (or any client of the live
//! view) publishes `geometry_msgs/Twist` messages in JSON on [`TELEOP_TOPIC`] through the
//! protocol's `clientPublish` capability ([`super::live`] receives them). Each message becomes
//! a bounded [`TeleopCommand`]:
//!
//! - `linear.x` is the forward speed `vx`, `linear.y` the sideways speed `vy` (left positive),
//!   `angular.z` the yaw rate (counter-clockwise positive), in the robot's heading frame (the
//!   ROS convention of `/cmd_vel`); `linear.z`, `angular.x` and `angular.y` are ignored, but
//!   must be finite like the others.
//! - Each value is clamped to its limit: `vx` in [`VX_RANGE`], `|vy|` at most [`VY_MAX`], `|yaw
//!   rate|` at most [`YAW_RATE_MAX`]; a clamp is a warning.
//! - A message that is not such a Twist (not JSON, a field missing or not a number, larger than
//!   [`MAX_TWIST_BYTES`]) or holds a value that is not finite is refused, with a warning: the
//!   last command stays as it was.
//!
//! The warnings are rate limited (at most one per kind and [`WARNING_PERIOD`], with the count
//! of those left out); the run logs them on `/events` (WARNING) and the live view sends each
//! one to the client that caused it as a protocol `status` message.
//!
//! The walk polls the latest command through a [`TeleopHandle`] once per control cycle: the
//! poll never blocks or allocates. What the walk does with a command (its timeout included) is
//! the walk's business; the handle only says what was received last, and when.

use std::cell::Cell;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError, TryLockError};
use std::time::{Duration, Instant};

use serde::Deserialize;

/// The topic of velocity commands (the ROS convention).
pub const TELEOP_TOPIC: &str = "/cmd_vel";

/// The schema names accepted for a Twist (ROS 1 and ROS 2 spellings).
pub const TWIST_SCHEMAS: [&str; 2] = ["geometry_msgs/Twist", "geometry_msgs/msg/Twist"];

/// Range of the forward speed `vx` \[m/s\] (backwards down to -0.1).
pub const VX_RANGE: [f64; 2] = [-0.1, 0.375];

/// Largest sideways speed `|vy|` \[m/s\].
pub const VY_MAX: f64 = 0.1;

/// Largest yaw rate \[rad/s\].
pub const YAW_RATE_MAX: f64 = 0.35;

/// Largest Twist message accepted \[bytes\] (a Twist in JSON is about 100 bytes).
pub const MAX_TWIST_BYTES: usize = 4096;

/// At most one warning of each kind is logged per period.
pub const WARNING_PERIOD: Duration = Duration::from_secs(1);

/// Warnings kept until the run logs them; more are counted, not kept.
const MAX_PENDING_WARNINGS: usize = 16;

/// A velocity command as the walk gets it: clamped to the limits, finite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeleopCommand {
    /// Forward speed \[m/s\], in [`VX_RANGE`].
    pub vx: f64,
    /// Sideways speed, left positive \[m/s\], within ±[`VY_MAX`].
    pub vy: f64,
    /// Yaw rate, counter-clockwise positive \[rad/s\], within ±[`YAW_RATE_MAX`].
    pub yaw_rate: f64,
    /// When the message arrived (wall clock), for a command timeout.
    pub received: Instant,
    /// The simulation time the run had reached (its last paced cycle) when it arrived \[s\].
    pub sim_time: f64,
    /// The number of commands accepted before this one (0 for the first): a new command has a
    /// new number.
    pub seq: u64,
}

/// Why a message on [`TELEOP_TOPIC`] was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TwistError {
    #[error("{0} bytes, more than the limit of {MAX_TWIST_BYTES}")]
    TooLarge(usize),
    #[error("not a geometry_msgs/Twist in JSON: {0}")]
    Malformed(String),
    #[error("{field} is {value}, not a finite number")]
    NonFinite { field: &'static str, value: f64 },
}

/// A value that was clamped to its limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clamp {
    pub field: &'static str,
    pub given: f64,
    pub used: f64,
}

#[derive(Deserialize)]
struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Deserialize)]
struct Twist {
    linear: Vector3,
    angular: Vector3,
}

/// The velocities `(vx, vy, yaw_rate)` of a Twist message in JSON, clamped to the limits,
/// with the clamps made (at most three).
pub fn parse_twist(payload: &[u8]) -> Result<([f64; 3], Vec<Clamp>), TwistError> {
    if payload.len() > MAX_TWIST_BYTES {
        return Err(TwistError::TooLarge(payload.len()));
    }
    let twist: Twist =
        serde_json::from_slice(payload).map_err(|e| TwistError::Malformed(e.to_string()))?;
    let fields = [
        ("linear.x", twist.linear.x),
        ("linear.y", twist.linear.y),
        ("linear.z", twist.linear.z),
        ("angular.x", twist.angular.x),
        ("angular.y", twist.angular.y),
        ("angular.z", twist.angular.z),
    ];
    if let Some(&(field, value)) = fields.iter().find(|(_, v)| !v.is_finite()) {
        return Err(TwistError::NonFinite { field, value });
    }
    let limits = [
        ("linear.x", twist.linear.x, VX_RANGE),
        ("linear.y", twist.linear.y, [-VY_MAX, VY_MAX]),
        ("angular.z", twist.angular.z, [-YAW_RATE_MAX, YAW_RATE_MAX]),
    ];
    let mut clamps = Vec::new();
    let values = limits.map(|(field, given, [lo, hi])| {
        let used = given.clamp(lo, hi);
        if used != given {
            clamps.push(Clamp { field, given, used });
        }
        used
    });
    Ok((values, clamps))
}

/// The kinds of warning, each rate limited on its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum WarningKind {
    /// A command clamped to the limits.
    Clamped,
    /// A message on an accepted channel refused.
    Refused,
    /// A client request or frame the server does not take (a channel other than a Twist on
    /// [`TELEOP_TOPIC`], an unknown channel id or opcode, a malformed request).
    Ignored,
}

const KINDS: usize = 3;

impl WarningKind {
    fn index(self) -> usize {
        match self {
            WarningKind::Clamped => 0,
            WarningKind::Refused => 1,
            WarningKind::Ignored => 2,
        }
    }
}

#[derive(Debug, Default)]
struct Warnings {
    /// When each kind was last let through.
    last: [Option<Instant>; KINDS],
    /// Warnings of each kind left out since.
    left_out: [u64; KINDS],
    /// Let through, waiting for the run to log them.
    pending: VecDeque<String>,
    /// Let through but not kept (`pending` was full), since the run last took them.
    dropped: u64,
}

/// The teleoperation state shared by the live view's client threads and the walk.
#[derive(Debug, Default)]
pub(super) struct Teleop {
    latest: Mutex<Option<TeleopCommand>>,
    accepted: AtomicU64,
    warnings: Mutex<Warnings>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl Teleop {
    /// A handle for the walk.
    pub(super) fn handle(self: &Arc<Self>) -> TeleopHandle {
        TeleopHandle {
            teleop: Arc::clone(self),
            last: Cell::new(None),
        }
    }

    /// Takes a Twist message that arrived at `received`, simulation time `sim_time`: stores
    /// its command, or refuses it. Returns the warning to give (already rate limited), if any.
    pub(super) fn receive(
        &self,
        payload: &[u8],
        received: Instant,
        sim_time: f64,
    ) -> Option<String> {
        match parse_twist(payload) {
            Ok(([vx, vy, yaw_rate], clamps)) => {
                let seq = self.accepted.fetch_add(1, Ordering::Relaxed);
                *lock(&self.latest) = Some(TeleopCommand {
                    vx,
                    vy,
                    yaw_rate,
                    received,
                    sim_time,
                    seq,
                });
                if clamps.is_empty() {
                    return None;
                }
                let what: Vec<String> = clamps
                    .iter()
                    .map(|c| format!("{} {} clamped to {}", c.field, c.given, c.used))
                    .collect();
                self.warn(
                    WarningKind::Clamped,
                    format!(
                        "{TELEOP_TOPIC}: {} (limits: linear.x [{}, {}] m/s, |linear.y| {VY_MAX} m/s, |angular.z| {YAW_RATE_MAX} rad/s)",
                        what.join(", "),
                        VX_RANGE[0],
                        VX_RANGE[1]
                    ),
                    received,
                )
            }
            Err(e) => self.warn(
                WarningKind::Refused,
                format!("{TELEOP_TOPIC}: message refused, the command is unchanged: {e}"),
                received,
            ),
        }
    }

    /// Rate-limits a warning of `kind` at `now`: the text to give (with the count of those of
    /// its kind left out since the last one), also kept for the run's log; `None` if it is
    /// left out.
    pub(super) fn warn(&self, kind: WarningKind, message: String, now: Instant) -> Option<String> {
        let mut w = lock(&self.warnings);
        let i = kind.index();
        if w.last[i].is_some_and(|t| now.duration_since(t) < WARNING_PERIOD) {
            w.left_out[i] += 1;
            return None;
        }
        w.last[i] = Some(now);
        let left_out = std::mem::take(&mut w.left_out[i]);
        let text = if left_out > 0 {
            format!(
                "teleop: {message} ({left_out} more like it in the last {} s not shown)",
                WARNING_PERIOD.as_secs_f64()
            )
        } else {
            format!("teleop: {message}")
        };
        if w.pending.len() < MAX_PENDING_WARNINGS {
            w.pending.push_back(text.clone());
        } else {
            w.dropped += 1;
        }
        Some(text)
    }

    /// Moves the warnings waiting to be logged into `out` (with a note of those not kept).
    pub(super) fn take_warnings(&self, out: &mut Vec<String>) {
        let mut w = lock(&self.warnings);
        out.extend(w.pending.drain(..));
        let dropped = std::mem::take(&mut w.dropped);
        if dropped > 0 {
            out.push(format!(
                "teleop: {dropped} more warnings were not kept (at most {MAX_PENDING_WARNINGS} wait to be logged)"
            ));
        }
    }
}

/// The walk's end of the teleoperation state: see the module doc. One handle per consumer
/// (clone it for another); it is `Send` but not `Sync`.
#[derive(Debug)]
pub struct TeleopHandle {
    teleop: Arc<Teleop>,
    /// The command last returned, for a poll that finds the slot busy.
    last: Cell<Option<TeleopCommand>>,
}

impl Clone for TeleopHandle {
    fn clone(&self) -> TeleopHandle {
        TeleopHandle {
            teleop: Arc::clone(&self.teleop),
            last: Cell::new(self.last.get()),
        }
    }
}

impl TeleopHandle {
    /// The latest command received (`None` before the first), without blocking or
    /// allocating: if a client thread is storing a command at this instant, the command this
    /// handle returned last (the new one comes with the next poll).
    pub fn latest_command(&self) -> Option<TeleopCommand> {
        match self.teleop.latest.try_lock() {
            Ok(latest) => self.last.set(*latest),
            Err(TryLockError::Poisoned(latest)) => self.last.set(*latest.into_inner()),
            Err(TryLockError::WouldBlock) => {}
        }
        self.last.get()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn twist(vx: &str, vy: &str, wz: &str) -> String {
        format!(r#"{{"linear":{{"x":{vx},"y":{vy},"z":0}},"angular":{{"x":0,"y":0,"z":{wz}}}}}"#)
    }

    #[test]
    fn twists_are_clamped_to_the_limits() {
        let (v, clamps) = parse_twist(twist("0.2", "-0.05", "0.1").as_bytes()).unwrap();
        assert_eq!(v, [0.2, -0.05, 0.1]);
        assert!(clamps.is_empty());
        let (v, clamps) = parse_twist(twist("1", "-0.5", "-2").as_bytes()).unwrap();
        assert_eq!(v, [0.375, -0.1, -0.35]);
        let fields: Vec<_> = clamps.iter().map(|c| (c.field, c.given)).collect();
        assert_eq!(
            fields,
            [("linear.x", 1.0), ("linear.y", -0.5), ("angular.z", -2.0)]
        );
        let (v, _) = parse_twist(twist("-1", "0.5", "2").as_bytes()).unwrap();
        assert_eq!(v, [-0.1, 0.1, 0.35]);
    }

    #[test]
    fn anything_but_a_finite_twist_is_refused() {
        for bad in [
            "",
            "{",
            "null",
            "[1,2]",
            r#"{"linear":{"x":0.1,"y":0},"angular":{"x":0,"y":0,"z":0}}"#,
            r#"{"linear":{"x":"0.1","y":0,"z":0},"angular":{"x":0,"y":0,"z":0}}"#,
            &twist("NaN", "0", "0"),
            &twist("Infinity", "0", "0"),
            &twist("1e999", "0", "0"),
            &twist("0", "-1e400", "0"),
        ] {
            assert!(parse_twist(bad.as_bytes()).is_err(), "{bad}");
        }
        let big = format!("{}{}", twist("0", "0", "0"), " ".repeat(MAX_TWIST_BYTES));
        assert_eq!(
            parse_twist(big.as_bytes()),
            Err(TwistError::TooLarge(big.len()))
        );
    }

    #[test]
    fn the_handle_returns_the_latest_command_and_warnings_are_rate_limited() {
        let teleop = Arc::new(Teleop::default());
        let handle = teleop.handle();
        assert_eq!(handle.latest_command(), None);
        let t0 = Instant::now();
        assert_eq!(
            teleop.receive(twist("0.1", "0", "0").as_bytes(), t0, 1.5),
            None
        );
        let first = handle.latest_command().unwrap();
        assert_eq!((first.vx, first.sim_time, first.seq), (0.1, 1.5, 0));
        // A clamp warns; the next ones within the period are counted, then reported.
        let warned = teleop.receive(twist("9", "0", "0").as_bytes(), t0, 1.6);
        assert!(warned.unwrap().contains("linear.x 9 clamped to 0.375"));
        assert_eq!(handle.latest_command().unwrap().vx, 0.375);
        for _ in 0..5 {
            assert_eq!(
                teleop.receive(twist("9", "0", "0").as_bytes(), t0, 1.7),
                None
            );
        }
        // A refusal is its own kind, and leaves the command as it was.
        let refused = teleop.receive(b"{", t0, 1.8).unwrap();
        assert!(refused.contains("message refused"), "{refused}");
        assert_eq!(handle.latest_command().unwrap().seq, 6);
        let later = t0 + WARNING_PERIOD;
        let warned = teleop.receive(twist("9", "0", "0").as_bytes(), later, 2.0);
        assert!(warned.unwrap().contains("(5 more like it"));
        let mut logged = Vec::new();
        teleop.take_warnings(&mut logged);
        assert_eq!(logged.len(), 3);
        teleop.take_warnings(&mut logged);
        assert_eq!(logged.len(), 3);
        // The handle keeps the command it returned last while the slot is busy.
        let busy = teleop.latest.lock().unwrap();
        assert_eq!(handle.latest_command().unwrap().seq, 6);
        drop(busy);
        assert_eq!(handle.latest_command().unwrap().seq, 7);
    }
}
