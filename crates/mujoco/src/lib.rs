//! Small safe wrapper over `mujoco-sys`, the raw bindings to Debian's MuJoCo 2.2.2.
//!
//! - [`Model`] loads and owns a compiled `mjModel` (from an MJCF file, a string, or a string
//!   plus extra in-memory files through MuJoCo's virtual file system). It is a cheap, clonable,
//!   `Send + Sync` handle; the `mjModel` is freed when the last handle goes.
//! - [`Data`] owns an `mjData` together with a handle to its [`Model`], so a long-running
//!   simulation can simply own a `Data` (`data.model()` gives the model back). Stepping,
//!   forward dynamics, kinematics, state access and contact queries live here; none of them
//!   allocates.
//! - Every load checks that the shared library's `mj_version()` equals the header version the
//!   bindings were generated for ([`mujoco_sys::MJ_VERSION_HEADER`]).
//! - On first load the crate installs MuJoCo error/warning handlers: warnings go to stderr
//!   (instead of `MUJOCO_LOG.TXT` plus stdout), the first [`MAX_PRINTED_WARNINGS`] of a process
//!   only (a diverging simulation warns at every step; [`Data::warning_count`] counts them
//!   all); a fatal MuJoCo error prints its message to
//!   stderr and aborts the process (MuJoCo's own handler would wait for Enter, then `exit(1)`;
//!   MuJoCo cannot continue after such an error either way). Loads are serialised by a lock,
//!   so the handlers are installed before any load and the MJCF parser/compiler, which uses
//!   process-global state, never runs twice at once. Stepping needs no lock.
//!
//! ```
//! use mujoco::{Data, Model, ObjType};
//!
//! let model = Model::from_xml_str(
//!     r#"<mujoco><worldbody><body name="ball" pos="0 0 1"><freejoint/>
//!        <geom type="sphere" size="0.1"/></body></worldbody></mujoco>"#,
//! )?;
//! let ball = model.name2id(ObjType::Body, "ball")?;
//! let mut data = Data::new(&model);
//! while data.time() < 0.1 {
//!     data.step();
//! }
//! data.forward();
//! assert!(data.xpos()[ball][2] < 1.0);
//! # Ok::<(), mujoco::MjError>(())
//! ```
//!
//! All `unsafe` code of the workspace lives in `mujoco-sys` and this crate; each block states
//! why it is sound.

mod contact;
mod data;
mod error;
mod handlers;
mod model;
mod raw;
mod types;
mod vfs;

pub use contact::Contact;
pub use data::Data;
pub use error::{check_version, library_version, MjError};
pub use handlers::MAX_PRINTED_WARNINGS;
pub use model::Model;
pub use types::{GeomType, JointType, ObjType, Warning};
