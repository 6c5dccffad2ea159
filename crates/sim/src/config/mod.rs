//! The walk configuration: every parameter of a closed-loop walk in one value, [`WalkConfig`],
//! read from a TOML file (`configs/walk/default.toml` holds the defaults) and validated before
//! any work starts.
//!
//! Sections (the file's tables) and what they configure:
//! - `[preview]`: the pattern generator (eq. 2-9; the paper's table by default);
//! - `[plan]`: the footstep plan and its timing (docs/method.md#reference-zmp-of-a-walk);
//! - `[feedback]`: eq. (29), `paux = k1 theta + k2 theta' + k3 (pref - p)`, gains per axis;
//! - `[inverse]`: the inverse system, plain (eq. 22) or stabilised with its poles (eq. 23);
//! - `[tau_adjust]`: reset (eq. 24) and virtual-time shift (eq. 28): what triggers a reset,
//!   whether tau is shifted, what happens without a root, how the other axis follows, the
//!   search window for `tau*`, and how fast the feet rejoin the plan after a jump;
//! - `[support_polygon]`: Section II.B, the auxiliary ZMP that moves the commanded ZMP into
//!   the support polygon the feet really make (part of `paux`: off with `[feedback]`);
//! - `[late_foot]`: the walk waits for a foot that lands late, done directly on virtual time
//!   (beyond eq. 28): `tau` slows (or holds) while the landing foot carries no load (off with
//!   `[feedback]` too);
//! - `[zmp_filter]`, `[touchdown]`, `[load_transfer]`, `[placement]`, `[compliance]`, `[multibody_correction]`,
//!   `[servo]`: additions beyond eq. (29), each with its own switch (`enabled`; for the servo
//!   ramp `interpolation`), applied to every variant alike (docs/method.md#closed-loop);
//! - `[swing]`, `[whole_body]`: the swing-foot profile and the CoM solve;
//! - `[fall]`: when a run counts as a fall or as walked;
//! - `[push]`, `[external_force]`, `[force_compensation]`: a push and a sustained force applied
//!   by the simulation (off by default), and the paper's Section II.A in the controller (on by
//!   default, estimated) ([`disturbance`]);
//! - `footsteps` (absent by default): a footstep plan walked instead of `[plan]`'s straight
//!   walk (`sim --footsteps FILE`, docs/footsteps.md), checked against
//!   [`zmp_core::FootstepLimits::default`].
//!
//! The variants are presets over one configuration ([`Variant::apply`]): `tau` leaves it as it
//! is, `no-time-shift` (the paper's Fig. 18) keeps the resets but not eq. (28), `no-tau`
//! switches `[tau_adjust]` off and runs the stabilised inverse (a plain one diverges without
//! resets), `open-loop` switches `[feedback]` and `[tau_adjust]` off.
//!
//! Every numeric key has a documented range, checked by [`WalkConfig::validate`]; [`file`](mod@file)
//! parses files and `--set section.key=VALUE` overrides and names the offending key and line.
//! The layer's errors are [`ConfigError`] (in [`error`](mod@error)): where an invalid key was
//! given, or that the control period does not fit a model's timestep.

pub mod commands;
pub mod disturbance;
pub mod error;
pub mod file;
pub mod footsteps;

pub use error::ConfigError;

pub use disturbance::{
    CompensationMode, CompensationPath, ExternalForceConfig, ForceCompensationConfig, ForcePoint,
    PushConfig, PushDirection, PushSize, PushTrigger,
};

use serde::{Deserialize, Deserializer, Serialize};
use zmp_core::{
    AuxConfig, Coupling, FootstepLimits, InverseKind, NoRoot, PreviewParams, ResetPolicy,
    ResetTrigger,
};

/// Largest number of steps of a walk.
pub const MAX_STEPS: usize = 1000;
/// Largest preview horizon `N` \[samples\] (zmp-core's limit).
pub const MAX_HORIZON: usize = zmp_core::params::MAX_HORIZON;
/// Largest tau search window, forward or backward \[s\] (zmp-core's limit).
pub const MAX_TAU_WINDOW: f64 = zmp_core::virtual_time::MAX_TAU_WINDOW;

/// Every parameter of a walk. See the module doc for the sections.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct WalkConfig {
    pub preview: PreviewParams,
    pub plan: PlanConfig,
    pub feedback: FeedbackConfig,
    pub inverse: InverseConfig,
    pub tau_adjust: TauAdjustConfig,
    pub support_polygon: SupportPolygonConfig,
    pub late_foot: LateFootConfig,
    pub zmp_filter: ZmpFilterConfig,
    pub swing: SwingConfig,
    pub touchdown: TouchdownConfig,
    pub load_transfer: LoadTransferConfig,
    pub placement: PlacementConfig,
    pub compliance: ComplianceConfig,
    pub multibody_correction: MultibodyCorrectionConfig,
    pub servo: ServoConfig,
    pub whole_body: WholeBodyConfig,
    pub fall: FallConfig,
    pub push: PushConfig,
    pub external_force: ExternalForceConfig,
    pub force_compensation: ForceCompensationConfig,
    /// A footstep plan (`sim --footsteps FILE`, docs/footsteps.md) walked instead of the
    /// straight walk of `[plan]`; absent by default (then `[plan]` is the plan).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub footsteps: Option<zmp_core::FootstepPlan>,
    /// Velocity commands (`sim --commands FILE`, docs/footsteps.md#velocity-commands) that
    /// steer the walk: its footsteps are planned online, at most `[plan].steps` of them;
    /// absent by default.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub commands: Option<commands::CommandScript>,
}

/// `[plan]`: a straight walk (see [`crate::control::gait`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanConfig {
    /// Number of swing phases, the closing step included; 1 to [`MAX_STEPS`].
    pub steps: usize,
    /// Distance between successive footprints along `x` \[m\], (0, 1]. The random plates have
    /// this length, so every footstep lands in the middle of a plate.
    pub step_length: f64,
    /// Lateral distance between the two footprint centres \[m\], [0.1, 0.5].
    pub step_width: f64,
    /// Duration of each single-support phase \[s\], [0.1, 10].
    pub single_support: f64,
    /// Duration of each double-support phase \[s\], [0.01, 10].
    pub double_support: f64,
    /// Virtual time of the first lift-off \[s\], [double_support, 10]; the robot stands in
    /// double support before it.
    pub start: f64,
}

impl Default for PlanConfig {
    fn default() -> Self {
        PlanConfig {
            steps: 10,
            step_length: 0.30,
            step_width: 0.16,
            single_support: 0.7,
            double_support: 0.1,
            start: 1.0,
        }
    }
}

/// Gains of eq. (29) for one axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisGains {
    /// On the body lean `theta` [m/rad], [-10, 10].
    pub k1: f64,
    /// On the body lean rate `theta'` [m s/rad], [-10, 10].
    pub k2: f64,
    /// On the ZMP error `pref - p` [-], [-10, 10].
    pub k3: f64,
}

/// `[feedback]`: eq. (29). `x` uses the forward lean (pitch), `y` the sideways lean (roll).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FeedbackConfig {
    /// Off: the open-loop pattern (`paux = 0`).
    pub enabled: bool,
    pub x: AxisGains,
    pub y: AxisGains,
}

impl Default for FeedbackConfig {
    fn default() -> Self {
        let gains = AxisGains {
            k1: 0.1,
            k2: 0.01,
            k3: 0.0,
        };
        FeedbackConfig {
            enabled: true,
            x: gains,
            y: gains,
        }
    }
}

impl FeedbackConfig {
    /// The gains of axis `a` (0 = x, 1 = y).
    pub fn axis(&self, a: usize) -> &AxisGains {
        if a == 0 {
            &self.x
        } else {
            &self.y
        }
    }
}

/// `[inverse]`: the inverse system that turns `paux` into `uaux` (eq. 20-23).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InverseConfig {
    /// `stabilised` (eq. 23, with `poles`) or `plain` (eq. 22, kept bounded by resets only:
    /// Section V.A).
    pub mode: InverseMode,
    /// Poles of `A1 + b1 Kinv`, each with `|pole| < 1` (exactly three); used when stabilised.
    #[serde(deserialize_with = "exactly")]
    pub poles: [f64; 3],
}

/// `[inverse].mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InverseMode {
    /// eq. (23): stabilised by pole assignment.
    Stabilised,
    /// eq. (22): the plain inverse, unstable without resets.
    Plain,
}

impl Default for InverseConfig {
    fn default() -> Self {
        InverseConfig {
            mode: InverseMode::Plain,
            poles: [0.95, 0.951, 0.0],
        }
    }
}

/// Shows a number in messages: as written for ordinary magnitudes, in exponent form for
/// huge or tiny ones (so that `1e308` does not print 309 digits).
pub fn number(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-5..1e16).contains(&v.abs()) {
        format!("{}", v + 0.0)
    } else {
        format!("{v:e}")
    }
}

/// `[tau_adjust]`: reset and virtual-time shift (eq. 24, 28); see `docs/paper-loop.md` for
/// what each policy does in a walk.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TauAdjustConfig {
    /// Off: never reset (the stabilised inverse only; a plain inverse then diverges, so the
    /// `no-tau` variant also makes the inverse stabilised).
    pub enabled: bool,
    /// Shift virtual time by eq. (28) at a reset. Off: the paper's Fig. 18 baseline, the reset
    /// "without using eq. (28)": `tau` runs on and `u` jumps (Fig. 10); `no_root`,
    /// `tolerance` and the windows play no part then.
    pub time_shift: bool,
    /// What the reset threshold is applied to: `uaux` (`|uaux|`, the paper's Section VI),
    /// `uaux_state` (`|uaux - d1 paux|`), `divergent` (the divergent component of the inverse
    /// system's state, in metres) or `periodic` (every `period`, no threshold).
    pub trigger: Trigger,
    /// Reset an axis when its trigger signal rises past this value, (0, 1000]: m/s for
    /// `uaux` and `uaux_state`, m for `divergent`.
    pub threshold: f64,
    /// With `trigger = "periodic"`: reset an axis once its inverse system has run this long
    /// since its last reset \[s\], [0.005, 10].
    pub period: f64,
    /// When eq. (28) has no root in the window: `skip` the reset, reset `in_place` (tau not
    /// shifted), reset at the `nearest` tau (the one of the window with the least
    /// `|gp(tau) - target|`), or `defer` it (retry every cycle, at `deadline` as `nearest`).
    pub no_root: NoRootPolicy,
    /// With `no_root = "defer"`: how long a reset waits for a root \[s\], [0, 5].
    pub deadline: f64,
    /// Largest `|gp(tau*) - target|` that counts as a root of eq. (28) [m/s], [0, 1000]; a
    /// residual `r` moves the pattern ZMP by `r dt` at once. 0: exact roots only.
    pub tolerance: f64,
    /// How the other axis follows: `shift_output` (the triggering axis is reset and picks
    /// tau*; the other keeps its `u` continuous through its inverse system's output) or
    /// `joint` (both axes reset at one tau*, the least squares of both axes' eq. 28).
    pub other_axis: OtherAxis,
    /// How far after `tau` the search for `tau*` looks \[s\], [0, MAX_TAU_WINDOW]. The default,
    /// 0.05 s, is half the double support: one reset never skips a double support
    /// (docs/push-recovery.md#the-forward-window-of-eq-28).
    pub window_forward: f64,
    /// How far before `tau` it may go \[s\], [0, MAX_TAU_WINDOW]; 0: virtual time never runs
    /// backwards (the paper's setting).
    pub window_backward: f64,
    /// Time constant with which the commanded feet rejoin the plan after a jump of virtual
    /// time \[s\], (0, 10].
    pub feet_rejoin: f64,
}

/// `[tau_adjust].trigger`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Trigger {
    Uaux,
    UauxState,
    Divergent,
    Periodic,
}

/// `[tau_adjust].no_root`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoRootPolicy {
    Skip,
    InPlace,
    Nearest,
    Defer,
}

/// `[tau_adjust].other_axis`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OtherAxis {
    ShiftOutput,
    Joint,
}

impl Default for TauAdjustConfig {
    fn default() -> Self {
        TauAdjustConfig {
            enabled: true,
            time_shift: true,
            trigger: Trigger::Periodic,
            threshold: 6.0,
            period: 0.2,
            no_root: NoRootPolicy::Nearest,
            deadline: 0.2,
            tolerance: 0.0,
            other_axis: OtherAxis::Joint,
            window_forward: 0.05,
            window_backward: 0.05,
            feet_rejoin: 0.05,
        }
    }
}

/// `[support_polygon]`: Section II.B of the paper, "the pattern generator should move the ZMP
/// into the actual support polygon by using the auxiliary ZMP"
/// ([`crate::control::support_polygon`]).
///
/// Each cycle, from the robot's own measurements only: the feet whose vertical force is above
/// `load` support the robot; the polygon is the sole of the one loaded foot, or the convex hull
/// of both soles, each shrunk by `margin` (the sole is 0.24 by 0.14 m), with the soles'
/// measured yaw, placed where the measured ZMP of eq. (29) is put (on the commanded footholds).
/// When the commanded ZMP `pref + paux` (paux of eq. 29) lies outside it, an extra auxiliary
/// ZMP moves it to the nearest point of the polygon. The correction follows that target
/// through a first-order filter of `time_constant` (a smooth release when a foot takes load),
/// but never leaves the commanded ZMP outside the polygon; it is added to `paux`, so it goes
/// through the same inverse system, reset and eq. (28) as eq. (29)'s. It is part of the auxiliary ZMP: the open-loop variant (no
/// `[feedback]`) has none. Off by default: with the stabilised inverse system and the
/// threshold reset (`configs/walk/stabilised.toml`) it makes the tracking worse and walks
/// fewer ±50 mm plates, and with the default's plain inverse it tracks worse too
/// (`docs/support-polygon.md`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupportPolygonConfig {
    pub enabled: bool,
    /// Distance by which each sole's rectangle is shrunk \[m\], [0, 0.07].
    pub margin: f64,
    /// Vertical force above which a foot counts as supporting \[N\], (0, 2000].
    pub load: f64,
    /// Time constant of the filter on the correction \[s\], [0, 1] (0: unfiltered).
    pub time_constant: f64,
}

impl Default for SupportPolygonConfig {
    fn default() -> Self {
        SupportPolygonConfig {
            enabled: false,
            margin: 0.02,
            load: 60.0,
            time_constant: 0.02,
        }
    }
}

/// `[late_foot]`: the walk waits for a foot that lands late, done directly on virtual time, a
/// mechanism beyond eq. (28): the change of walking speed that the paper obtains as a side
/// effect of the auxiliary ZMP (abstract, Section VI), imposed where the ground "cannot
/// realize the reference ZMP" (Section II.B) ([`crate::control::support_polygon::LateFoot`],
/// [`zmp_core::BipedPattern::step_with`]).
///
/// Each cycle: once the plan is past a foot's planned touchdown (the double support after its
/// swing, and the single support that follows), it wants load on that foot; while the foot
/// carries at most `load` by its force sensor and has not carried more since the touchdown,
/// virtual time advances by `rate dt` instead of `dt` (0 holds it), for at most `max_hold`
/// of real time per landing. The pattern runs on at the held `tau` (no jump), the touchdown
/// handling searches down in real time, and eq. (28) does not move `tau` ahead while it is
/// held; with `catch_up` a reset (eq. 24, 28) is requested when the wait ends. It applies to every variant with the auxiliary ZMP (tau, no-time-shift, no-tau: the
/// hold is not eq. 28's shift; the open loop has neither). Off by default
/// (`docs/support-polygon.md#holding-virtual-time-while-the-foot-is-late`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LateFootConfig {
    pub enabled: bool,
    /// Rate of virtual time while the landing foot is late, `tau` advancing by `rate dt` per
    /// cycle \[-\], [0, 1] (0: held).
    pub rate: f64,
    /// Vertical force above which the landing foot counts as loaded \[N\], (0, 2000].
    pub load: f64,
    /// Longest slowing per landing, in real time \[s\], [0, 1]; then `tau` runs at `dt` again
    /// (a foot that never finds ground does not stop the walk).
    pub max_hold: f64,
    /// Request a reset (eq. 24, 28, by `[tau_adjust]`; none without resets) in the first cycle
    /// after the wait, so that eq. (28) may move `tau` to where the pattern's state is.
    pub catch_up: bool,
}

impl Default for LateFootConfig {
    fn default() -> Self {
        LateFootConfig {
            enabled: false,
            rate: 0.0,
            load: 60.0,
            max_hold: 0.3,
            catch_up: false,
        }
    }
}

/// `[zmp_filter]`: first-order low-pass filter on the measured ZMP used in eq. (29) (contact
/// impacts make the raw centre of pressure jump).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ZmpFilterConfig {
    pub enabled: bool,
    /// Time constant \[s\], (0, 1].
    pub time_constant: f64,
}

impl Default for ZmpFilterConfig {
    fn default() -> Self {
        ZmpFilterConfig {
            enabled: true,
            time_constant: 0.03,
        }
    }
}

/// `[placement]`: the swing foot lands where the plan puts it in the world, and the body
/// returns onto the pattern over the stance foot. The legs are commanded relative to the
/// commanded waist, so an error of the robot's pose (servo lag, the body leaning, a stance foot
/// that tipped on a plate edge) moves the swing foot with it; without this the errors add up
/// from step to step and the feet land centimetres short of their plates' middles.
///
/// From swing phase `from` until the foot has landed (the ground search included), the
/// correction `c` of the foot's horizontal target follows `c' = (p_plan - p_measured) /
/// time_constant`, with `p_measured` the measured sole centre (in simulation the true one; on
/// a robot leg odometry from the stance foot). Once the foot has landed, `c` decays to 0 with
/// the time constant `stance_return`: the stance leg then moves the body by `-c`, onto the
/// pattern relative to where the foot really stands.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlacementConfig {
    pub enabled: bool,
    /// Time constant of the correction \[s\], (0, 10].
    pub time_constant: f64,
    /// Swing phase (0 lift-off, 1 planned touchdown) from which the error is fed back, [0, 1].
    pub from: f64,
    /// Time constant with which a standing foot's correction returns to 0 \[s\], (0, 100].
    pub stance_return: f64,
}

impl Default for PlacementConfig {
    fn default() -> Self {
        PlacementConfig {
            enabled: true,
            time_constant: 0.05,
            from: 0.75,
            stance_return: 0.3,
        }
    }
}

/// `[swing]`: the swing-foot profile (see [`crate::control::swing`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SwingConfig {
    /// Clearance above the higher of lift-off and nominal ground \[m\], [0, 0.3] (0.09: the
    /// swing clears a plate 7 cm above the nominal ground, docs/walk-quality.md#the-swing-clearance).
    pub clearance: f64,
    /// Share of the swing phase taken by the descent to the nominal touchdown height, which
    /// ends at touchdown, [0.05, 0.7] (0.36; longer, the foot comes down more slowly and meets
    /// a higher plate at a lower speed, docs/walk-quality.md#the-landing-speed).
    pub descent: f64,
    /// Depth below the nominal ground at which the descent ends, at the planned touchdown
    /// \[m\], [0, 0.1] (0; with the touchdown handling only: the foot meets a plate lower than the
    /// nominal ground sooner, and the nominal ground before the planned touchdown).
    pub landing_depth: f64,
}

impl Default for SwingConfig {
    fn default() -> Self {
        SwingConfig {
            clearance: 0.09,
            descent: 0.36,
            landing_depth: 0.0,
        }
    }
}

/// `[touchdown]`: a descending swing foot stops where it meets the ground and stands there; a
/// foot that has not met the ground at the planned touchdown keeps descending slowly.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TouchdownConfig {
    /// Off: every foot lands at the nominal height 0.
    pub enabled: bool,
    /// Vertical force above which a descending foot counts as landed \[N\], (0, 2000].
    pub force: f64,
    /// Speed of the search for the ground after the planned touchdown [m/s], (0, 2].
    pub search_speed: f64,
    /// Lowest sole height the search goes to \[m\], [0, 0.3].
    pub search_depth: f64,
    /// Time constant \[s\] of each of the two first-order stages through which the waist
    /// height follows the ground under the supporting feet, [0, 1]; 0: at once, as the double
    /// support's interpolation between the feet's heights gives it
    /// ([`crate::control::support_height`], docs/walk-quality.md#the-waist-height-at-a-landing).
    pub height_follow: f64,
}

impl Default for TouchdownConfig {
    fn default() -> Self {
        TouchdownConfig {
            enabled: true,
            force: 60.0,
            search_speed: 0.4,
            search_depth: 0.06,
            height_follow: 0.05,
        }
    }
}

/// `[load_transfer]`: the vertical force of each foot follows the share the plan gives it
/// (foot force difference control, docs/walk-quality.md#the-load-transfer). The difference
/// of the feet's heights `dz` (left minus right, added half to each sole target) follows
/// `d dz/dt = (df - df_ref) / damping - dz / time_constant`, `df` the measured left minus
/// right vertical force and `df_ref` the same for the plan's share: the reference ZMP's
/// position between the feet in double support, all on the stance foot in single support.
/// A foot that carries less than its share is pressed down, the other lifted. For every
/// variant alike (it acts on the feet, like `[touchdown]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoadTransferConfig {
    /// On by default (docs/walk-quality.md#the-load-transfer).
    pub enabled: bool,
    /// Force error per unit rate of `dz` \[N s/m\], (0, 1e7].
    pub damping: f64,
    /// Time constant of the return of `dz` to 0 \[s\], (0, 100].
    pub time_constant: f64,
    /// Largest `|dz|` \[m\], [0, 0.1].
    pub limit: f64,
}

impl Default for LoadTransferConfig {
    fn default() -> Self {
        LoadTransferConfig {
            enabled: true,
            damping: 10000.0,
            time_constant: 0.1,
            limit: 0.03,
        }
    }
}

/// `[compliance]`: ankle damping control (see [`crate::control::compliance`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ComplianceConfig {
    pub enabled: bool,
    /// Ankle torque damping `D` [N m s/rad], (0, 1e6].
    pub ankle_damping: f64,
    /// Time constant of the ankle angles' return to zero while the foot carries load \[s\],
    /// (0, 100].
    pub ankle_return: f64,
    /// Time constant of their return to zero while the foot carries no load (in the air) \[s\],
    /// (0, 100].
    pub air_return: f64,
    /// Largest ankle correction \[rad\], [0, 1].
    pub ankle_limit: f64,
    /// Half-extent `[x, y]` of the sole region where the desired pressure is kept \[m\], each
    /// in [0, 0.2] (the sole is 0.24 by 0.14 m).
    #[serde(deserialize_with = "exactly")]
    pub cop_margin: [f64; 2],
}

impl Default for ComplianceConfig {
    fn default() -> Self {
        ComplianceConfig {
            enabled: true,
            ankle_damping: 500.0,
            ankle_return: 0.5,
            air_return: 0.2,
            ankle_limit: 0.2,
            cop_margin: [0.08, 0.045],
        }
    }
}

/// `[multibody_correction]`: the reference ZMP corrected for the multibody robot.
///
/// The cart-table model leaves out the swing leg and the links' motion relative to the CoM, so
/// the whole-body motion that follows the pattern has another ZMP than the cart's. Before the
/// walk, the planned motion (the pattern without feedback, footholds and swing feet on flat
/// ground, the waist solve of every cycle) is computed with the link CoM kinematics, and its
/// multibody ZMP `p_mb` ([`crate::control::multibody`]) compared with the reference. The
/// reference given to the preview controller becomes `pref - c` with `c <- c + (p_mb - pref)`,
/// repeated `iterations` times, so that the multibody ZMP of the planned motion lies on `pref`.
/// This is the second stage of Kajita et al., "Biped walking pattern generation by using
/// preview control of zero-moment point" (ICRA 2003), done offline on the whole plan instead
/// of with a second preview controller. The correction is a function of virtual time, so it
/// follows the jumps of eq. (28); the reference ZMP of eq. (29), of the compliance and of the
/// reports stays `pref`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MultibodyCorrectionConfig {
    pub enabled: bool,
    /// Fixed-point iterations `c <- c + (p_mb - pref)`, [1, 10].
    pub iterations: usize,
}

impl Default for MultibodyCorrectionConfig {
    fn default() -> Self {
        MultibodyCorrectionConfig {
            enabled: true,
            iterations: 3,
        }
    }
}

/// `[servo]`: how the joint targets reach the position servos.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServoConfig {
    /// First-order hold of the servo controls: between two control cycles the controls ramp
    /// linearly, physics step by physics step, from the last cycle's targets to this cycle's
    /// (which are the targets for the next cycle's time), as a servo loop running faster than
    /// the pattern interpolates its references. Without it (zero-order hold) the targets jump
    /// every 5 ms: with 20000 N m/rad leg servos every jump is a torque impulse, and the
    /// contact forces (and the measured centre of pressure) ring with the control period.
    pub interpolation: bool,
    /// Velocity feed-forward: the servo force `kp (ctrl - q) - kv q'` of the model brakes
    /// every moving joint by `kv q'`, so a joint that follows a moving target lags it by
    /// `kv / kp` (15 ms for the legs). With this on, the servos get
    /// `ctrl = q_ref + (kv / kp) q_ref'` (`q_ref'` the backward difference of the joint targets
    /// over one cycle): a PD servo on the moving target. Off by default (README, "Walk
    /// quality"): it halves the servo CoM error on flat ground but does not reduce the
    /// centre-of-pressure error, and on plates the target jumps of touchdown handling and tau
    /// adjust become velocity spikes.
    pub feedforward: bool,
}

impl Default for ServoConfig {
    fn default() -> Self {
        ServoConfig {
            interpolation: true,
            feedforward: false,
        }
    }
}

/// `[whole_body]`: the waist position that puts the whole-body CoM on the pattern's CoM.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WholeBodyConfig {
    /// Fixed-point iterations of the CoM solve per cycle, [0, 10].
    pub com_iterations: usize,
}

impl Default for WholeBodyConfig {
    fn default() -> Self {
        WholeBodyConfig { com_iterations: 2 }
    }
}

/// `[fall]`: the outcome of a run (docs/method.md#closed-loop).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FallConfig {
    /// Time the robot stands under its servos before the controller starts \[s\], [0, 10].
    pub settle_time: f64,
    /// Standing time after the end of the plan that counts as having walked \[s\], [0, 60].
    pub stand_after: f64,
    /// Waist drop below its starting height above the ground that counts as a fall \[m\],
    /// (0, 1].
    pub waist_drop: f64,
    /// Body lean that counts as a fall \[rad\], (0, 1.5].
    pub lean: f64,
}

impl Default for FallConfig {
    fn default() -> Self {
        FallConfig {
            settle_time: 0.3,
            stand_after: 1.0,
            waist_drop: 0.25,
            lean: 0.6,
        }
    }
}

/// The variants compared, with identical gains: presets over one configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// The configuration as it is: eq. (29) feedback, the inverse system of `[inverse]`,
    /// reset and tau adjust (eq. 28) by `[tau_adjust]`.
    Tau,
    /// The paper's Fig. 18 baseline: the same resets, "without using eq. (28)" (virtual time
    /// not shifted, `u` jumps at each reset as in Fig. 10).
    NoTimeShift,
    /// eq. (29) feedback through the inverse system only (no reset, no eq. 28).
    NoTau,
    /// No feedback: the open-loop pattern.
    OpenLoop,
}

impl Variant {
    /// The variants `sim sweep` runs by default, in output order; `--variants` also accepts
    /// the Fig. 18 baseline ([`Variant::NoTimeShift`], in [`Variant::EVERY`]).
    pub const ALL: [Variant; 3] = [Variant::Tau, Variant::NoTau, Variant::OpenLoop];

    /// Every variant, in output order (the order of `Ord`).
    pub const EVERY: [Variant; 4] = [
        Variant::Tau,
        Variant::NoTimeShift,
        Variant::NoTau,
        Variant::OpenLoop,
    ];

    /// This variant's preset over `config`.
    pub fn apply(self, mut config: WalkConfig) -> WalkConfig {
        match self {
            Variant::Tau => {}
            Variant::NoTimeShift => config.tau_adjust.time_shift = false,
            Variant::NoTau => {
                config.tau_adjust.enabled = false;
                // The plain inverse (eq. 22) is bounded by its resets only and diverges
                // without them (the paper's Fig. 7: the default loop falls in its second step).
                // Never reset, the variant runs the stabilised inverse of eq. (23) with the
                // poles of `[inverse]`, as the paper's Section VI does; the gains stay.
                config.inverse.mode = InverseMode::Stabilised;
            }
            Variant::OpenLoop => {
                config.feedback.enabled = false;
                config.tau_adjust.enabled = false;
            }
        }
        config
    }

    /// Name used in summaries and files.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Tau => "tau",
            Variant::NoTimeShift => "no-time-shift",
            Variant::NoTau => "no-tau",
            Variant::OpenLoop => "open-loop",
        }
    }

    /// The variant of a name (`tau`, `no-time-shift`, `no-tau`, `open-loop`).
    pub fn from_name(name: &str) -> Option<Variant> {
        Variant::EVERY.into_iter().find(|v| v.name() == name)
    }
}

/// An array of exactly `N` numbers: a longer or shorter one is an error, not cut or padded.
fn exactly<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
    let values = Vec::<f64>::deserialize(d)?;
    let len = values.len();
    values.try_into().map_err(|_| {
        serde::de::Error::invalid_length(len, &format!("exactly {N} numbers").as_str())
    })
}

/// A key of the configuration out of its range: `section.key` and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyError {
    /// Dotted path of the key, e.g. `feedback.x.k1`.
    pub key: String,
    pub reason: String,
}

/// The range check of every input key (the walk configuration and the scenario files of
/// [`crate::offline::scenario`]): `value` finite and in `(lo, hi]` (`open_lo`) or `[lo, hi]`.
pub(crate) fn in_range(
    key: &str,
    value: f64,
    lo: f64,
    hi: f64,
    open_lo: bool,
) -> Result<(), KeyError> {
    let ok = value.is_finite() && (if open_lo { value > lo } else { value >= lo }) && value <= hi;
    if ok {
        Ok(())
    } else {
        let lo_bracket = if open_lo { '(' } else { '[' };
        Err(KeyError {
            key: key.to_owned(),
            reason: format!("must be in {lo_bracket}{lo}, {hi}], got {}", number(value)),
        })
    }
}

/// The range check of every count of an input ([`in_range`] for whole numbers): `value` in
/// `[lo, hi]`.
pub(crate) fn count_in_range(
    key: &str,
    value: usize,
    lo: usize,
    hi: usize,
) -> Result<(), KeyError> {
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(KeyError {
            key: key.to_owned(),
            reason: format!("must be in [{lo}, {hi}], got {value}"),
        })
    }
}

/// The ranges of `[preview]`, the one check of the preview parameters of a walk configuration
/// and of a scenario file: `g` in (0, 100], `zc` in (0, 10], `dt` in [1e-4, 0.1], `q` and `r` in
/// (0, 1e12], `horizon` in [1, [`MAX_HORIZON`]]. The error names the key as `preview.KEY`.
pub(crate) fn validate_preview(p: &PreviewParams) -> Result<(), KeyError> {
    in_range("preview.g", p.g, 0.0, 100.0, true)?;
    in_range("preview.zc", p.zc, 0.0, 10.0, true)?;
    in_range("preview.dt", p.dt, 1e-4, 0.1, false)?;
    const MAX_WEIGHT: f64 = 1e12;
    if p.q == 0.0 {
        return Err(KeyError {
            key: "preview.q".into(),
            reason: format!(
                "must be > 0, got 0: with Q = 0 the cost of eq. (6) weighs only the input, and \
                 no preview controller stabilises the cart-table (range (0, {MAX_WEIGHT}])"
            ),
        });
    }
    in_range("preview.q", p.q, 0.0, MAX_WEIGHT, true)?;
    in_range("preview.r", p.r, 0.0, MAX_WEIGHT, true)?;
    count_in_range("preview.horizon", p.horizon, 1, MAX_HORIZON)
}

impl WalkConfig {
    /// Number of swings of the walk: the footstep plan's, or `[plan].steps`.
    pub fn steps(&self) -> usize {
        self.footsteps.as_ref().map_or(self.plan.steps, |p| p.len())
    }

    /// Checks every key against its documented range; the error names the first offending key.
    pub fn validate(&self) -> Result<(), KeyError> {
        validate_preview(&self.preview)?;
        let g = &self.plan;
        count_in_range("plan.steps", g.steps, 1, MAX_STEPS)?;
        in_range("plan.step_length", g.step_length, 0.0, 1.0, true)?;
        in_range("plan.step_width", g.step_width, 0.1, 0.5, false)?;
        in_range("plan.single_support", g.single_support, 0.1, 10.0, false)?;
        in_range("plan.double_support", g.double_support, 0.01, 10.0, false)?;
        in_range("plan.start", g.start, g.double_support, 10.0, false)?;
        if let Some(script) = &self.commands {
            script.check().map_err(|(key, reason)| KeyError {
                key: format!("commands.{key}"),
                reason,
            })?;
            if self.footsteps.is_some() {
                return Err(KeyError {
                    key: "commands".into(),
                    reason: "a walk has footsteps or commands, not both".into(),
                });
            }
        }
        if let Some(plan) = &self.footsteps {
            plan.validate(&FootstepLimits::default())
                .map_err(|e| KeyError {
                    key: if e.index == 0 {
                        format!("footsteps.{}", e.key)
                    } else {
                        format!("footsteps step {}: {}", e.index, e.key)
                    },
                    reason: e.reason,
                })?;
        }
        for (axis, gains) in [("x", &self.feedback.x), ("y", &self.feedback.y)] {
            for (name, k) in [("k1", gains.k1), ("k2", gains.k2), ("k3", gains.k3)] {
                in_range(&format!("feedback.{axis}.{name}"), k, -10.0, 10.0, false)?;
            }
        }
        for (i, pole) in self.inverse.poles.iter().enumerate() {
            if !(pole.is_finite() && pole.abs() < 1.0) {
                return Err(KeyError {
                    key: "inverse.poles".into(),
                    reason: format!(
                        "pole {i} must lie inside the unit circle, got {}",
                        number(*pole)
                    ),
                });
            }
        }
        let t = &self.tau_adjust;
        in_range("tau_adjust.threshold", t.threshold, 0.0, 1000.0, true)?;
        in_range("tau_adjust.period", t.period, 0.005, 10.0, false)?;
        in_range(
            "tau_adjust.deadline",
            t.deadline,
            0.0,
            MAX_TAU_WINDOW,
            false,
        )?;
        in_range("tau_adjust.tolerance", t.tolerance, 0.0, 1000.0, false)?;
        in_range(
            "tau_adjust.window_forward",
            t.window_forward,
            0.0,
            MAX_TAU_WINDOW,
            false,
        )?;
        in_range(
            "tau_adjust.window_backward",
            t.window_backward,
            0.0,
            MAX_TAU_WINDOW,
            false,
        )?;
        in_range("tau_adjust.feet_rejoin", t.feet_rejoin, 0.0, 10.0, true)?;
        let s = &self.support_polygon;
        in_range("support_polygon.margin", s.margin, 0.0, 0.07, false)?;
        in_range("support_polygon.load", s.load, 0.0, 2000.0, true)?;
        in_range(
            "support_polygon.time_constant",
            s.time_constant,
            0.0,
            1.0,
            false,
        )?;
        let l = &self.late_foot;
        in_range("late_foot.rate", l.rate, 0.0, 1.0, false)?;
        in_range("late_foot.load", l.load, 0.0, 2000.0, true)?;
        in_range("late_foot.max_hold", l.max_hold, 0.0, 1.0, false)?;
        let f = &self.zmp_filter;
        in_range("zmp_filter.time_constant", f.time_constant, 0.0, 1.0, true)?;
        in_range("swing.clearance", self.swing.clearance, 0.0, 0.3, false)?;
        in_range("swing.descent", self.swing.descent, 0.05, 0.7, false)?;
        in_range(
            "swing.landing_depth",
            self.swing.landing_depth,
            0.0,
            0.1,
            false,
        )?;
        let d = &self.touchdown;
        in_range("touchdown.force", d.force, 0.0, 2000.0, true)?;
        in_range("touchdown.search_speed", d.search_speed, 0.0, 2.0, true)?;
        in_range("touchdown.search_depth", d.search_depth, 0.0, 0.3, false)?;
        in_range("touchdown.height_follow", d.height_follow, 0.0, 1.0, false)?;
        let t = &self.load_transfer;
        in_range("load_transfer.damping", t.damping, 0.0, 1e7, true)?;
        in_range(
            "load_transfer.time_constant",
            t.time_constant,
            0.0,
            100.0,
            true,
        )?;
        in_range("load_transfer.limit", t.limit, 0.0, 0.1, false)?;
        let p = &self.placement;
        in_range("placement.time_constant", p.time_constant, 0.0, 10.0, true)?;
        in_range("placement.from", p.from, 0.0, 1.0, false)?;
        in_range("placement.stance_return", p.stance_return, 0.0, 100.0, true)?;
        let c = &self.compliance;
        in_range("compliance.ankle_damping", c.ankle_damping, 0.0, 1e6, true)?;
        in_range("compliance.ankle_return", c.ankle_return, 0.0, 100.0, true)?;
        in_range("compliance.air_return", c.air_return, 0.0, 100.0, true)?;
        in_range("compliance.ankle_limit", c.ankle_limit, 0.0, 1.0, false)?;
        for m in c.cop_margin {
            in_range("compliance.cop_margin", m, 0.0, 0.2, false)?;
        }
        count_in_range(
            "multibody_correction.iterations",
            self.multibody_correction.iterations,
            1,
            10,
        )?;
        count_in_range(
            "whole_body.com_iterations",
            self.whole_body.com_iterations,
            0,
            10,
        )?;
        let fall = &self.fall;
        in_range("fall.settle_time", fall.settle_time, 0.0, 10.0, false)?;
        in_range("fall.stand_after", fall.stand_after, 0.0, 60.0, false)?;
        in_range("fall.waist_drop", fall.waist_drop, 0.0, 1.0, true)?;
        in_range("fall.lean", fall.lean, 0.0, 1.5, true)?;
        disturbance::validate(
            &self.push,
            &self.external_force,
            &self.force_compensation,
            &self.plan,
        )?;
        Ok(())
    }

    /// The inverse-system and tau-adjust settings of `zmp-core` (eq. 22-24, 28).
    pub fn aux(&self) -> AuxConfig {
        let t = &self.tau_adjust;
        let inverse = match self.inverse.mode {
            InverseMode::Stabilised => InverseKind::Stabilised(self.inverse.poles),
            InverseMode::Plain => InverseKind::Plain,
        };
        let trigger = match t.trigger {
            Trigger::Uaux => ResetTrigger::Uaux(t.threshold),
            Trigger::UauxState => ResetTrigger::UauxState(t.threshold),
            Trigger::Divergent => ResetTrigger::Divergent(t.threshold),
            Trigger::Periodic => ResetTrigger::Periodic(t.period),
        };
        let no_root = match t.no_root {
            NoRootPolicy::Skip => NoRoot::Skip,
            NoRootPolicy::InPlace => NoRoot::InPlace,
            NoRootPolicy::Nearest => NoRoot::Nearest,
            NoRootPolicy::Defer => NoRoot::Defer(t.deadline),
        };
        let coupling = match t.other_axis {
            OtherAxis::ShiftOutput => Coupling::ShiftOutput,
            OtherAxis::Joint => Coupling::Joint,
        };
        AuxConfig {
            inverse,
            reset: t.enabled.then_some(ResetPolicy {
                trigger,
                time_shift: t.time_shift,
                no_root,
                coupling,
                tolerance: t.tolerance,
            }),
            tau_window: t.window_forward,
            tau_backward: t.window_backward,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_variants_switch_only_their_sections() {
        let c = WalkConfig::default();
        c.validate().unwrap();
        assert_eq!(Variant::Tau.apply(c.clone()), c);
        let no_tau = Variant::NoTau.apply(c.clone());
        assert!(!no_tau.tau_adjust.enabled && no_tau.feedback.enabled);
        let open = Variant::OpenLoop.apply(c.clone());
        assert!(!open.tau_adjust.enabled && !open.feedback.enabled);
        assert_eq!(open.feedback.x, c.feedback.x);
        assert_eq!(Variant::from_name("no-tau"), Some(Variant::NoTau));
    }

    #[test]
    fn out_of_range_keys_are_named() {
        let mut c = WalkConfig::default();
        c.inverse.poles[2] = 7.0;
        assert_eq!(c.validate().unwrap_err().key, "inverse.poles");
        let mut c = WalkConfig::default();
        c.plan.steps = MAX_STEPS + 1;
        assert_eq!(c.validate().unwrap_err().key, "plan.steps");
        let mut c = WalkConfig::default();
        c.preview.q = 0.0;
        assert_eq!(c.validate().unwrap_err().key, "preview.q");
        let mut c = WalkConfig::default();
        c.feedback.y.k2 = f64::NAN;
        assert_eq!(c.validate().unwrap_err().key, "feedback.y.k2");
    }
}
