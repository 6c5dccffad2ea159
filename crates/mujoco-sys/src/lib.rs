//! Raw FFI bindings to Debian's MuJoCo 2.2.2 (`libmujoco-dev`, `libmujoco.so.2.2.2`).
//!
//! Decision: the bindings are generated once with bindgen by `generate.sh` (in this crate's
//! directory) from `/usr/include/mujoco/mujoco.h` and committed as `src/bindings.rs`. Builds
//! therefore need neither libclang nor bindgen, they are fast, and the bindings stay pinned to
//! the 2.2.2 headers they were made from. The allowlist in `generate.sh` keeps only what the
//! safe wrapper (`mujoco` crate) uses: the model/data/contact/VFS structs, loading, stepping,
//! kinematics, name lookup, contact forces, version query and the object/joint/geom/sensor/
//! warning enums (as constant modules such as [`mjtObj_`]). `build.rs` only links the `mujoco`
//! shared library.
//!
//! Everything here is `unsafe` to use; see the `mujoco` crate for the safe API.

/// The `mjVERSION_HEADER` of the headers these bindings were generated from (MuJoCo 2.2.2).
/// The safe wrapper compares it with [`mj_version`] of the loaded library.
pub const MJ_VERSION_HEADER: i32 = 222;

#[allow(
    non_snake_case,
    non_camel_case_types,
    non_upper_case_globals,
    clippy::all,
    clippy::pedantic,
    missing_docs
)]
mod bindings;

pub use bindings::*;

// The generated constant and our typed copy must agree (checked at compile time).
const _: () = assert!(bindings::mjVERSION_HEADER as i32 == MJ_VERSION_HEADER);
