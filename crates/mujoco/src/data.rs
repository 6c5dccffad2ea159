//! [`Data`]: the simulation state (`mjData`) of a [`Model`], with stepping and queries.

use std::alloc::{handle_alloc_error, Layout};
use std::fmt;
use std::ptr::NonNull;

use mujoco_sys::mjData;

use crate::raw::{count, rows, rows_mut, slice, slice_mut};
use crate::{Contact, MjError, Model, Warning};

/// Simulation state of a model. Owns its `mjData` (freed on drop) and a handle to the
/// [`Model`] it was made for, so a long-running simulation only needs to own a `Data`.
/// None of the methods allocates.
pub struct Data {
    model: Model,
    raw: NonNull<mjData>,
}

// SAFETY: the mjData is a heap block owned exclusively by this value and MuJoCo has no thread
// affinity; the model handle is Send + Sync. Data is deliberately not Sync.
unsafe impl Send for Data {}

/// Defines read-only and mutable accessors for flat `mjData` arrays whose length is a model
/// count field.
macro_rules! data_arrays {
    ($($(#[$doc:meta])* $name:ident $(/ $name_mut:ident)?: $n:ident;)*) => {
        $(
            $(#[$doc])*
            pub fn $name(&self) -> &[f64] {
                let n = count(self.model_raw().$n);
                // SAFETY: mj_makeData allocated this array with `$n` elements; it lives as
                // long as `self` and is not written while `&self` is borrowed.
                unsafe { slice(self.d().$name, n) }
            }
            $(
                #[doc = concat!("Mutable [`Data::", stringify!($name), "`].")]
                pub fn $name_mut(&mut self) -> &mut [f64] {
                    let n = count(self.model_raw().$n);
                    // SAFETY: as above; `&mut self` makes the slice the only access.
                    unsafe { slice_mut(self.d_mut().$name, n) }
                }
            )?
        )*
    };
}

/// As `data_arrays`, for `count x K` arrays viewed as `&[[f64; K]]`.
macro_rules! data_rows {
    ($($(#[$doc:meta])* $name:ident $(/ $name_mut:ident)?: [$k:literal], $n:ident;)*) => {
        $(
            $(#[$doc])*
            pub fn $name(&self) -> &[[f64; $k]] {
                let n = count(self.model_raw().$n);
                // SAFETY: mj_makeData allocated this array with `$n x $k` elements; it lives
                // as long as `self` and is not written while `&self` is borrowed.
                unsafe { rows::<f64, $k>(self.d().$name, n) }
            }
            $(
                #[doc = concat!("Mutable [`Data::", stringify!($name), "`].")]
                pub fn $name_mut(&mut self) -> &mut [[f64; $k]] {
                    let n = count(self.model_raw().$n);
                    // SAFETY: as above; `&mut self` makes the slice the only access.
                    unsafe { rows_mut::<f64, $k>(self.d_mut().$name, n) }
                }
            )?
        )*
    };
}

impl Data {
    /// Makes the state for `model`, reset to the model's default (`qpos0`, zero velocity).
    pub fn new(model: &Model) -> Data {
        // SAFETY: the model pointer is valid; mj_makeData only reads the model.
        let ptr = unsafe { mujoco_sys::mj_makeData(model.as_ptr()) };
        let Some(raw) = NonNull::new(ptr) else {
            // mj_makeData returns null only when it cannot allocate.
            handle_alloc_error(Layout::new::<mjData>());
        };
        Data {
            model: model.clone(),
            raw,
        }
    }

    /// The model this state belongs to.
    pub fn model(&self) -> &Model {
        &self.model
    }

    fn model_raw(&self) -> &mujoco_sys::mjModel {
        // SAFETY: the model handle keeps the pointer valid; it is only read.
        unsafe { &*self.model.as_ptr() }
    }

    fn d(&self) -> &mjData {
        // SAFETY: the pointer is valid while `self` lives; `&self` only reads.
        unsafe { self.raw.as_ref() }
    }

    fn d_mut(&mut self) -> &mut mjData {
        // SAFETY: the pointer is valid while `self` lives and `&mut self` is exclusive.
        unsafe { self.raw.as_mut() }
    }

    /// Runs one MuJoCo function `f(m, d)` on this state.
    fn run(&mut self, f: unsafe extern "C" fn(*const mujoco_sys::mjModel, *mut mjData)) {
        // SAFETY: `f` is one of MuJoCo's `(const mjModel*, mjData*)` functions, the data was
        // made for this model, and `&mut self` gives exclusive access to the data.
        unsafe { f(self.model.as_ptr(), self.raw.as_ptr()) }
    }

    /// Advances the simulation by one time step (`mj_step`).
    ///
    /// As in MuJoCo, quantities computed from positions (`xpos`, `site_xpos`, `subtree_com`,
    /// contacts, sensors, ...) afterwards belong to the state at the *start* of the step;
    /// `qpos`/`qvel`/`time` are the integrated ones. Call [`Data::forward`] (or
    /// [`Data::kinematics`]) to bring the derived quantities up to date when that matters.
    pub fn step(&mut self) {
        self.run(mujoco_sys::mj_step);
    }

    /// First half of a step (`mj_step1`: everything up to the controls); set controls, then
    /// call [`Data::step2`].
    pub fn step1(&mut self) {
        self.run(mujoco_sys::mj_step1);
    }

    /// Second half of a step (`mj_step2`: forces from the controls, integration).
    pub fn step2(&mut self) {
        self.run(mujoco_sys::mj_step2);
    }

    /// Forward dynamics without integration (`mj_forward`): positions, velocities, forces,
    /// accelerations, contacts and sensors of the current state.
    pub fn forward(&mut self) {
        self.run(mujoco_sys::mj_forward);
    }

    /// Forward kinematics only (`mj_kinematics`): body, geom and site poses from `qpos`.
    pub fn kinematics(&mut self) {
        self.run(mujoco_sys::mj_kinematics);
    }

    /// Centres of mass (`mj_comPos`: `subtree_com`, `xipos`-based quantities). Needs
    /// up-to-date kinematics: call [`Data::kinematics`] first after changing `qpos`.
    pub fn com_pos(&mut self) {
        self.run(mujoco_sys::mj_comPos);
    }

    /// Kinematics then centres of mass: after it, `xpos`, `xipos` and `subtree_com` match the
    /// current `qpos` (for whole-body CoM queries of a posture).
    pub fn kinematics_and_com(&mut self) {
        self.kinematics();
        self.com_pos();
    }

    /// Resets to the model's default state (`mj_resetData`).
    pub fn reset(&mut self) {
        self.run(mujoco_sys::mj_resetData);
    }

    /// Resets to keyframe `key` (`mj_resetDataKeyframe`).
    pub fn reset_keyframe(&mut self, key: usize) -> Result<(), MjError> {
        let nkey = self.model.nkey();
        let out_of_range = MjError::IndexOutOfRange {
            kind: "keyframe",
            index: key,
            count: nkey,
        };
        if key >= nkey {
            return Err(out_of_range);
        }
        let key = i32::try_from(key).map_err(|_| out_of_range)?;
        // SAFETY: data made for this model, exclusive access, 0 <= key < nkey.
        unsafe { mujoco_sys::mj_resetDataKeyframe(self.model.as_ptr(), self.raw.as_ptr(), key) };
        Ok(())
    }

    /// Simulation time (s).
    pub fn time(&self) -> f64 {
        self.d().time
    }

    /// Sets the simulation time (s); it must be finite.
    pub fn set_time(&mut self, t: f64) -> Result<(), MjError> {
        if !t.is_finite() {
            return Err(MjError::InvalidValue {
                what: "time",
                value: t,
            });
        }
        self.d_mut().time = t;
        Ok(())
    }

    data_arrays! {
        /// Generalised positions (length `nq`).
        qpos / qpos_mut: nq;
        /// Generalised velocities (length `nv`).
        qvel / qvel_mut: nv;
        /// Generalised accelerations of the last step (length `nv`).
        qacc: nv;
        /// Actuator activations (length `na`).
        act / act_mut: na;
        /// Controls (length `nu`).
        ctrl / ctrl_mut: nu;
        /// Applied generalised forces (length `nv`), kept across steps.
        qfrc_applied / qfrc_applied_mut: nv;
        /// Generalised actuator forces (length `nv`).
        qfrc_actuator: nv;
        /// Actuator forces in actuation space (length `nu`).
        actuator_force: nu;
        /// All sensor values (length `nsensordata`); see [`Data::sensor`].
        sensordata: nsensordata;
    }

    data_rows! {
        /// Applied Cartesian force and torque per body `[fx fy fz tx ty tz]` at the body's
        /// centre of mass, world frame; kept across steps.
        xfrc_applied / xfrc_applied_mut: [6], nbody;
        /// Body frame positions (world).
        xpos: [3], nbody;
        /// Body frame orientations (w x y z, world).
        xquat: [4], nbody;
        /// Body frame rotation matrices (row-major, world).
        xmat: [9], nbody;
        /// Body centre-of-mass positions (world).
        xipos: [3], nbody;
        /// Centre of mass of each body's subtree (world); entry 0 covers the whole model.
        subtree_com: [3], nbody;
        /// Body velocities `[angular, linear]` at the subtree CoM, world orientation.
        cvel: [6], nbody;
        /// External (contact and applied) force on each body, same convention as `cvel`.
        cfrc_ext: [6], nbody;
        /// Geom positions (world).
        geom_xpos: [3], ngeom;
        /// Geom rotation matrices (row-major, world).
        geom_xmat: [9], ngeom;
        /// Site positions (world).
        site_xpos: [3], nsite;
        /// Site rotation matrices (row-major, world).
        site_xmat: [9], nsite;
        /// Mocap body positions (world).
        mocap_pos / mocap_pos_mut: [3], nmocap;
        /// Mocap body orientations (w x y z, world).
        mocap_quat / mocap_quat_mut: [4], nmocap;
    }

    /// The values of sensor `id` (a slice of `sensordata` of length `sensor_dim[id]`).
    pub fn sensor(&self, id: usize) -> Result<&[f64], MjError> {
        let model = &self.model;
        let nsensor = model.nsensor();
        if id >= nsensor {
            return Err(MjError::IndexOutOfRange {
                kind: "sensor",
                index: id,
                count: nsensor,
            });
        }
        let adr = count(model.sensor_adr()[id]);
        let dim = count(model.sensor_dim()[id]);
        // MuJoCo lays sensors out contiguously inside sensordata, so this is in range.
        Ok(&self.sensordata()[adr..adr + dim])
    }

    /// Number of active contacts.
    pub fn ncon(&self) -> usize {
        count(self.d().ncon)
    }

    /// Contact `i` of the current state with its force; `None` if `i >= ncon`.
    pub fn contact(&self, i: usize) -> Option<Contact> {
        if i >= self.ncon() {
            return None;
        }
        let index = i32::try_from(i).ok()?;
        // SAFETY: `contact` holds at least `ncon` entries (ncon <= nconmax) and i < ncon.
        let c = unsafe { &*self.d().contact.add(i) };
        let mut force = [0.0; 6];
        // SAFETY: data made for this model, 0 <= index < ncon, `force` has the 6 entries
        // mj_contactForce writes; it only reads model and data.
        unsafe {
            mujoco_sys::mj_contactForce(
                self.model.as_ptr(),
                self.raw.as_ptr(),
                index,
                force.as_mut_ptr(),
            );
        }
        Some(Contact {
            geom1: count(c.geom1),
            geom2: count(c.geom2),
            pos: c.pos,
            frame: c.frame,
            dist: c.dist,
            dim: count(c.dim),
            force,
        })
    }

    /// All active contacts of the current state (no allocation; each item is a copy).
    pub fn contacts(&self) -> impl Iterator<Item = Contact> + '_ {
        (0..self.ncon()).filter_map(move |i| self.contact(i))
    }

    /// How often MuJoCo raised `warning` since the last reset of the counters (MuJoCo resets
    /// the data after bad qpos/qvel/qacc and then sets the counter again, so these survive).
    pub fn warning_count(&self, warning: Warning) -> i32 {
        self.d().warning[warning.index()].number
    }

    /// Whether `qpos` and `qvel` are all finite.
    pub fn is_finite(&self) -> bool {
        self.qpos().iter().chain(self.qvel()).all(|v| v.is_finite())
    }

    /// Whether the simulation blew up: non-finite state, or MuJoCo found bad numbers in qpos,
    /// qvel or qacc (it then resets the state, so the state alone does not show it).
    pub fn diverged(&self) -> bool {
        !self.is_finite()
            || [Warning::BadQpos, Warning::BadQvel, Warning::BadQacc]
                .iter()
                .any(|&w| self.warning_count(w) > 0)
    }
}

impl Drop for Data {
    fn drop(&mut self) {
        // SAFETY: the pointer came from mj_makeData and is freed exactly once, here (the model
        // handle is dropped afterwards, so the model outlives its data).
        unsafe { mujoco_sys::mj_deleteData(self.raw.as_ptr()) };
    }
}

impl fmt::Debug for Data {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Data")
            .field("time", &self.time())
            .field("qpos", &self.qpos())
            .field("qvel", &self.qvel())
            .field("ncon", &self.ncon())
            .finish()
    }
}
