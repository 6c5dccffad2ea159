//! `zmp-core`: the biped walking pattern generator of Kajita et al., "Biped Walking Pattern
//! Generator allowing Auxiliary ZMP Control" (IROS 2006), for one horizontal axis at a time.
//!
//! How the modules fit together:
//! - [`params`] and [`cart`]: the cart-table model (eq. 2-4) and its exact discretisation
//!   (eq. 5); [`riccati`] solves the Riccati equation; [`preview`] turns them into the preview
//!   gains `K`, `f_i` and the closed loop `A` (eq. 6-12); [`transfer`] gives `G(z)` (eq. 16).
//! - [`generator`]: the closed-loop pattern generator driven by the internal signal `u`
//!   (eq. 10-11), one step per control cycle.
//! - [`inverse`]: the inverse system that maps the auxiliary ZMP `paux` to `uaux`, plain
//!   (eq. 20-22), stabilised by pole assignment (eq. 23) and with reset (eq. 24).
//! - [`reference`](mod@reference): the reference ZMP of a step plan and its sampled track; [`virtual_time`]:
//!   the preview input as a function of virtual time (eq. 25) and the search for the shifted
//!   virtual time at a reset (eq. 28).
//! - [`footsteps`]: footstep plans as data (each step's foot, pose and durations), their
//!   bounds and the reference ZMP of a walk built from them.
//! - [`offline`]: one-axis offline runs reproducing the paper's figures.
//!
//! The per-cycle calls ([`AxisGenerator::step`], [`InverseSystem::step`], [`preview_input`],
//! [`ReferenceTrack::value`], [`TauSearch::find`]) never allocate.
//!
//! A two-axis pattern with an auxiliary ZMP (see `examples/two_axis.rs` for a longer one):
//!
//! ```
//! use zmp_core::{
//!     AuxConfig, BipedPattern, InverseKind, PreviewGains, PreviewParams, ReferenceTrack, ResetPolicy,
//! };
//!
//! let params = PreviewParams::default();
//! let gains = PreviewGains::new(&params)?;
//! // One 0.3 m step forward at 1 s, onto the left foot at y = 0.08 m.
//! let x = ReferenceTrack::from_fn(params.dt, 5.0, |t| if t < 1.0 { 0.0 } else { 0.3 })?;
//! let y = ReferenceTrack::from_fn(params.dt, 5.0, |t| if t < 1.0 { 0.0 } else { 0.08 })?;
//! let config = AuxConfig {
//!     inverse: InverseKind::Stabilised([0.95, 0.951, 0.0]),
//!     reset: Some(ResetPolicy::uaux_threshold(3.0)),
//!     tau_window: 0.25,
//!     tau_backward: 0.0,
//! };
//! let mut pattern = BipedPattern::new(gains, [x, y], [0.0, 0.0], config)?;
//! for _ in 0..600 {
//!     // paux from a stabiliser (eq. 29) would go here; none in this example.
//!     let cycle = pattern.step([0.0, 0.0]);
//!     assert!(cycle.next[0].x.is_finite());
//! }
//! let [sx, sy] = pattern.state();
//! assert!((sx.x - 0.3).abs() < 0.01 && (sy.x - 0.08).abs() < 0.01);
//! # Ok::<(), zmp_core::ZmpError>(())
//! ```
//!
//! The defaults are the paper's table (`R = 1e-10`); the printed eq. (16) corresponds to
//! `Q/R = 1e3` for its third pole (see [`PreviewParams`]).

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod biped;
pub mod cart;
pub mod error;
pub mod footsteps;
pub mod generator;
pub mod inverse;
pub mod offline;
pub mod params;
pub mod preview;
pub mod reference;
pub mod riccati;
pub mod transfer;
pub mod virtual_time;

pub use biped::{
    AuxConfig, BipedCycle, BipedPattern, Coupling, CycleInput, InverseKind, NoRoot, Reset,
    ResetKind, ResetPolicy, ResetTrigger,
};
pub use cart::CartState;
pub use error::ZmpError;
pub use footsteps::{
    reachable, Foot, FootPose, Footstep, FootstepData, FootstepError, FootstepLimits, FootstepPlan,
    InitialFeet, StepPhase,
};
pub use generator::AxisGenerator;
pub use inverse::InverseSystem;
pub use offline::{run, AuxSignal, InverseMode, OfflineConfig, OfflineRun, Sample};
pub use params::PreviewParams;
pub use preview::PreviewGains;
pub use reference::{ReferenceTrack, StepPlan};
pub use transfer::TransferFunction;
pub use virtual_time::{preview_input, TauOutcome, TauSearch};

/// The README's example runs as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeExample;
