//! [`Model`]: a loaded, compiled MuJoCo model (`mjModel`).

use std::ffi::{c_char, CStr, CString};
use std::fmt;
use std::path::Path;
use std::ptr::NonNull;
use std::sync::Arc;

use mujoco_sys::{mjModel, MJ_VERSION_HEADER};

use crate::error::{check_version, library_version};
use crate::raw::{count, rows, slice};
use crate::vfs::Vfs;
use crate::{handlers, GeomType, JointType, MjError, ObjType};

/// Name under which an XML string is placed in the virtual file system.
const MAIN_VFS_NAME: &str = "__main__.xml";
/// Size of the buffer that receives MuJoCo's load error message.
const ERROR_BUFFER: usize = 1000;

/// Owns the `mjModel` pointer; frees it on drop.
struct RawModel(NonNull<mjModel>);

impl Drop for RawModel {
    fn drop(&mut self) {
        // SAFETY: the pointer came from mj_loadXML and is freed exactly once, here.
        unsafe { mujoco_sys::mj_deleteModel(self.0.as_ptr()) };
    }
}

// SAFETY: the mjModel is a plain heap block owned by this value; MuJoCo has no thread affinity,
// so it may be freed or used from any thread.
unsafe impl Send for RawModel {}
// SAFETY: through a shared reference the model is only read (every MuJoCo function this crate
// calls with a shared model takes `const mjModel*`, and MuJoCo supports many threads stepping
// their own mjData against one mjModel). Writes need `&mut Model` and a unique `Arc`.
unsafe impl Sync for RawModel {}

/// A compiled MuJoCo model. Cloning is cheap and shares the same `mjModel`; [`crate::Data`]
/// holds such a clone. Settings (`set_timestep`, `set_gravity`) can only change while the
/// handle is unique, i.e. before any `Data` is made from it.
#[derive(Clone)]
pub struct Model {
    raw: Arc<RawModel>,
}

/// Defines accessors for per-object model arrays: `name: type, count field` for flat arrays,
/// `name: [type; N], count field` for `count x N` arrays.
macro_rules! model_arrays {
    ($($(#[$doc:meta])* $name:ident: $t:ty, $n:ident;)*) => {
        $(
            $(#[$doc])*
            pub fn $name(&self) -> &[$t] {
                let m = self.m();
                // SAFETY: MuJoCo allocates this array with `$n` elements for the lifetime of
                // the model, and the model is not written while `&self` is borrowed.
                unsafe { slice(m.$name, count(m.$n)) }
            }
        )*
    };
}

macro_rules! model_rows {
    ($($(#[$doc:meta])* $name:ident: [$t:ty; $k:literal], $n:ident;)*) => {
        $(
            $(#[$doc])*
            pub fn $name(&self) -> &[[$t; $k]] {
                let m = self.m();
                // SAFETY: MuJoCo allocates this array with `$n x $k` elements for the lifetime
                // of the model, and the model is not written while `&self` is borrowed.
                unsafe { rows::<$t, $k>(m.$name, count(m.$n)) }
            }
        )*
    };
}

impl Model {
    /// Loads and compiles an MJCF (or URDF) file. Missing files give [`MjError::Io`]; files
    /// MuJoCo rejects give [`MjError::Load`] with MuJoCo's message.
    pub fn from_xml_file(path: impl AsRef<Path>) -> Result<Model, MjError> {
        let path = path.as_ref();
        std::fs::metadata(path).map_err(|source| MjError::Io {
            path: path.to_owned(),
            source,
        })?;
        let c_path = path_to_cstring(path)?;
        load(&c_path, None, &path.display().to_string())
    }

    /// Loads and compiles MJCF text, passed to MuJoCo through its virtual file system.
    pub fn from_xml_str(xml: &str) -> Result<Model, MjError> {
        Model::from_xml_str_with_files(xml, &[])
    }

    /// Loads MJCF text together with extra in-memory files (included MJCF files, meshes ...),
    /// each given as `(file name, contents)`. The main text may refer to them by file name
    /// (e.g. `<include file="robot.xml"/>`); MuJoCo's VFS ignores directories in names.
    pub fn from_xml_str_with_files(main: &str, files: &[(&str, &[u8])]) -> Result<Model, MjError> {
        let mut vfs = Vfs::new();
        vfs.add(MAIN_VFS_NAME, main.as_bytes())
            .map_err(|e| match e {
                MjError::Vfs(message) => MjError::Load {
                    path_or_name: "<xml string>".into(),
                    message,
                },
                other => other,
            })?;
        for (name, contents) in files {
            vfs.add(name, contents)?;
        }
        let c_name = CString::new(MAIN_VFS_NAME).map_err(|_| MjError::InteriorNul {
            what: "file name",
            value: MAIN_VFS_NAME.into(),
        })?;
        load(&c_name, Some(&vfs), "<xml string>")
    }

    fn m(&self) -> &mjModel {
        // SAFETY: the pointer is valid while `self.raw` lives; shared access only reads.
        unsafe { self.raw.0.as_ref() }
    }

    /// Exclusive access for changing settings; [`MjError::ModelShared`] if other handles exist.
    fn m_mut(&mut self) -> Result<&mut mjModel, MjError> {
        let raw = Arc::get_mut(&mut self.raw).ok_or(MjError::ModelShared)?;
        // SAFETY: this is the only handle (Arc::get_mut succeeded) and it is borrowed mutably,
        // so nothing else can read or write the model meanwhile.
        Ok(unsafe { raw.0.as_mut() })
    }

    /// The raw pointer, for the `Data` functions of this crate.
    pub(crate) fn as_ptr(&self) -> *const mjModel {
        self.raw.0.as_ptr()
    }

    /// Number of generalised coordinates (`qpos` length).
    pub fn nq(&self) -> usize {
        count(self.m().nq)
    }
    /// Number of degrees of freedom (`qvel` length).
    pub fn nv(&self) -> usize {
        count(self.m().nv)
    }
    /// Number of actuators (`ctrl` length).
    pub fn nu(&self) -> usize {
        count(self.m().nu)
    }
    /// Number of activation states (`act` length).
    pub fn na(&self) -> usize {
        count(self.m().na)
    }
    /// Number of bodies, including the world body 0.
    pub fn nbody(&self) -> usize {
        count(self.m().nbody)
    }
    /// Number of joints.
    pub fn njnt(&self) -> usize {
        count(self.m().njnt)
    }
    /// Number of geoms.
    pub fn ngeom(&self) -> usize {
        count(self.m().ngeom)
    }
    /// Number of sites.
    pub fn nsite(&self) -> usize {
        count(self.m().nsite)
    }
    /// Number of sensors.
    pub fn nsensor(&self) -> usize {
        count(self.m().nsensor)
    }
    /// Total number of sensor values (`sensordata` length).
    pub fn nsensordata(&self) -> usize {
        count(self.m().nsensordata)
    }
    /// Number of keyframes.
    pub fn nkey(&self) -> usize {
        count(self.m().nkey)
    }
    /// Number of mocap bodies.
    pub fn nmocap(&self) -> usize {
        count(self.m().nmocap)
    }

    /// Number of objects of a kind in the model.
    pub fn count(&self, kind: ObjType) -> usize {
        let m = self.m();
        let n = match kind {
            ObjType::Body => m.nbody,
            ObjType::Joint => m.njnt,
            ObjType::Dof => m.nv,
            ObjType::Geom => m.ngeom,
            ObjType::Site => m.nsite,
            ObjType::Camera => m.ncam,
            ObjType::Light => m.nlight,
            ObjType::Mesh => m.nmesh,
            ObjType::HField => m.nhfield,
            ObjType::Material => m.nmat,
            ObjType::Equality => m.neq,
            ObjType::Tendon => m.ntendon,
            ObjType::Actuator => m.nu,
            ObjType::Sensor => m.nsensor,
            ObjType::Numeric => m.nnumeric,
            ObjType::Text => m.ntext,
            ObjType::Key => m.nkey,
        };
        count(n)
    }

    /// Simulation time step in seconds (`opt.timestep`).
    pub fn timestep(&self) -> f64 {
        self.m().opt.timestep
    }

    /// Sets the time step; it must be finite and positive, and the handle unique.
    pub fn set_timestep(&mut self, dt: f64) -> Result<(), MjError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(MjError::InvalidValue {
                what: "timestep",
                value: dt,
            });
        }
        self.m_mut()?.opt.timestep = dt;
        Ok(())
    }

    /// Largest number of iterations of the constraint solver per step (`opt.iterations`).
    pub fn solver_iterations(&self) -> i32 {
        self.m().opt.iterations
    }

    /// Gravity vector (`opt.gravity`, m/s^2).
    pub fn gravity(&self) -> [f64; 3] {
        self.m().opt.gravity
    }

    /// Sets the gravity vector; all components finite, the handle unique.
    pub fn set_gravity(&mut self, g: [f64; 3]) -> Result<(), MjError> {
        if let Some(&bad) = g.iter().find(|v| !v.is_finite()) {
            return Err(MjError::InvalidValue {
                what: "gravity",
                value: bad,
            });
        }
        self.m_mut()?.opt.gravity = g;
        Ok(())
    }

    /// Index of the object of `kind` called `name`; [`MjError::UnknownName`] if there is none.
    pub fn name2id(&self, kind: ObjType, name: &str) -> Result<usize, MjError> {
        let unknown = || MjError::UnknownName {
            kind: kind.label(),
            name: name.to_owned(),
        };
        let c_name = CString::new(name).map_err(|_| unknown())?;
        // SAFETY: valid model and NUL-terminated name; mj_name2id only reads them.
        let id = unsafe { mujoco_sys::mj_name2id(self.as_ptr(), kind.raw(), c_name.as_ptr()) };
        usize::try_from(id).map_err(|_| unknown())
    }

    /// Name of object `id` of `kind`; `None` if it is unnamed, out of range, or not UTF-8.
    pub fn id2name(&self, kind: ObjType, id: usize) -> Option<&str> {
        if id >= self.count(kind) {
            return None;
        }
        let id = i32::try_from(id).ok()?;
        // SAFETY: valid model, id in range; MuJoCo returns null or a pointer into the model's
        // name buffer, which lives (unchanged) as long as `self`.
        let ptr = unsafe { mujoco_sys::mj_id2name(self.as_ptr(), kind.raw(), id) };
        if ptr.is_null() {
            return None;
        }
        // SAFETY: non-null, NUL-terminated, valid for the lifetime of `&self` (see above).
        unsafe { CStr::from_ptr(ptr) }.to_str().ok()
    }

    model_arrays! {
        /// Parent body of each body (world body 0 is its own parent).
        body_parentid: i32, nbody;
        /// Top-level ancestor (child of the world) of each body.
        body_rootid: i32, nbody;
        /// Number of joints of each body.
        body_jntnum: i32, nbody;
        /// First joint of each body.
        body_jntadr: i32, nbody;
        /// Mass of each body (kg).
        body_mass: f64, nbody;
        /// Mass of the subtree rooted at each body (kg).
        body_subtreemass: f64, nbody;
        /// Reference configuration `qpos0` (length `nq`): each hinge's and slide's `ref`, the
        /// unit quaternion for a ball, the body's position and orientation for a free joint.
        /// Hinges and slides measure their `qpos` from it.
        qpos0: f64, nq;
        /// Type of each joint (raw `mjtJoint`; see [`Model::joint_type`]).
        jnt_type: i32, njnt;
        /// First `qpos` index of each joint.
        jnt_qposadr: i32, njnt;
        /// First `qvel`/dof index of each joint.
        jnt_dofadr: i32, njnt;
        /// Body each joint belongs to.
        jnt_bodyid: i32, njnt;
        /// Whether each joint has limits (0/1).
        jnt_limited: u8, njnt;
        /// Type of each geom (raw `mjtGeom`; see [`Model::geom_type_of`]).
        geom_type: i32, ngeom;
        /// Body each geom belongs to.
        geom_bodyid: i32, ngeom;
        /// Mesh (or height field) id of each geom, -1 if none.
        geom_dataid: i32, ngeom;
        /// Body each site belongs to.
        site_bodyid: i32, nsite;
        /// Type of each sensor (raw `mjtSensor`).
        sensor_type: i32, nsensor;
        /// Object id each sensor is attached to.
        sensor_objid: i32, nsensor;
        /// Index of each sensor's first value in `sensordata`.
        sensor_adr: i32, nsensor;
        /// Number of values of each sensor.
        sensor_dim: i32, nsensor;
        /// Whether each actuator's control is clamped to its range (0/1).
        actuator_ctrllimited: u8, nu;
    }

    model_rows! {
        /// Position of each body's frame in its parent's frame.
        body_pos: [f64; 3], nbody;
        /// Orientation (w x y z) of each body's frame in its parent's frame.
        body_quat: [f64; 4], nbody;
        /// Centre of mass of each body in its own frame.
        body_ipos: [f64; 3], nbody;
        /// Joint limits `[lo, hi]` (rad or m); meaningful where `jnt_limited` is 1.
        jnt_range: [f64; 2], njnt;
        /// Joint axis in the body frame.
        jnt_axis: [f64; 3], njnt;
        /// Joint anchor in the body frame.
        jnt_pos: [f64; 3], njnt;
        /// Geom size parameters (meaning depends on the type: half-sizes for boxes, radius and
        /// half-length for capsules and cylinders, ...).
        geom_size: [f64; 3], ngeom;
        /// Geom position in its body's frame.
        geom_pos: [f64; 3], ngeom;
        /// Geom orientation (w x y z) in its body's frame.
        geom_quat: [f64; 4], ngeom;
        /// Geom colour (r g b a).
        geom_rgba: [f32; 4], ngeom;
        /// Site position in its body's frame.
        site_pos: [f64; 3], nsite;
        /// Site orientation (w x y z) in its body's frame.
        site_quat: [f64; 4], nsite;
        /// Transmission target of each actuator: `[id, -1]` (a joint id for joint actuators).
        actuator_trnid: [i32; 2], nu;
        /// Control range `[lo, hi]` of each actuator.
        actuator_ctrlrange: [f64; 2], nu;
        /// Force range `[lo, hi]` of each actuator.
        actuator_forcerange: [f64; 2], nu;
        /// Gear of each actuator (first entry scales joint transmissions).
        actuator_gear: [f64; 6], nu;
        /// Gain parameters of each actuator (`mjNGAIN` = 10 in MuJoCo 2.2).
        actuator_gainprm: [f64; 10], nu;
        /// Bias parameters of each actuator (`mjNBIAS` = 10 in MuJoCo 2.2): for a position
        /// servo `[0, -kp, -kv, ...]`.
        actuator_biasprm: [f64; 10], nu;
    }

    /// Type of joint `id`; `None` if out of range.
    pub fn joint_type(&self, id: usize) -> Option<JointType> {
        JointType::from_raw(*self.jnt_type().get(id)?)
    }

    /// Type of geom `id`; `None` if out of range.
    pub fn geom_type_of(&self, id: usize) -> Option<GeomType> {
        GeomType::from_raw(*self.geom_type().get(id)?)
    }

    /// The `qpos` stored in keyframe `key` (length `nq`).
    pub fn key_qpos(&self, key: usize) -> Result<&[f64], MjError> {
        let (nkey, nq) = (self.nkey(), self.nq());
        if key >= nkey {
            return Err(MjError::IndexOutOfRange {
                kind: "keyframe",
                index: key,
                count: nkey,
            });
        }
        let m = self.m();
        // SAFETY: key_qpos holds nkey x nq values for the model's lifetime; key < nkey.
        let all = unsafe { slice(m.key_qpos, nkey * nq) };
        Ok(&all[key * nq..(key + 1) * nq])
    }

    /// The `ctrl` stored in keyframe `key` (length `nu`).
    pub fn key_ctrl(&self, key: usize) -> Result<&[f64], MjError> {
        let (nkey, nu) = (self.nkey(), self.nu());
        if key >= nkey {
            return Err(MjError::IndexOutOfRange {
                kind: "keyframe",
                index: key,
                count: nkey,
            });
        }
        let m = self.m();
        // SAFETY: key_ctrl holds nkey x nu values for the model's lifetime; key < nkey.
        let all = unsafe { slice(m.key_ctrl, nkey * nu) };
        Ok(&all[key * nu..(key + 1) * nu])
    }
}

impl fmt::Debug for Model {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Model")
            .field("nq", &self.nq())
            .field("nv", &self.nv())
            .field("nu", &self.nu())
            .field("nbody", &self.nbody())
            .field("njnt", &self.njnt())
            .field("ngeom", &self.ngeom())
            .field("nsensor", &self.nsensor())
            .field("timestep", &self.timestep())
            .finish()
    }
}

#[cfg(unix)]
fn path_to_cstring(path: &Path) -> Result<CString, MjError> {
    use std::os::unix::ffi::OsStrExt;
    CString::new(path.as_os_str().as_bytes()).map_err(|_| MjError::InteriorNul {
        what: "path",
        value: path.display().to_string(),
    })
}

#[cfg(not(unix))]
fn path_to_cstring(path: &Path) -> Result<CString, MjError> {
    let text = path.to_str().ok_or_else(|| MjError::InteriorNul {
        what: "path (not UTF-8)",
        value: path.display().to_string(),
    })?;
    CString::new(text).map_err(|_| MjError::InteriorNul {
        what: "path",
        value: text.to_owned(),
    })
}

/// MuJoCo's multi-line message (`XML Error: ...`, an empty line, `Element 'x', line N`) as one
/// line: its non-empty lines, trimmed, joined by `; ` (by a space after a line ending in `:`).
fn one_line(text: &str) -> String {
    let mut line = String::new();
    for part in text.lines().map(str::trim).filter(|l| !l.is_empty()) {
        if !line.is_empty() {
            line.push_str(if line.ends_with(':') { " " } else { "; " });
        }
        line.push_str(part);
    }
    line
}

/// Checks the version, then runs `mj_loadXML` under the load lock.
fn load(file: &CStr, vfs: Option<&Vfs>, label: &str) -> Result<Model, MjError> {
    check_version(MJ_VERSION_HEADER, library_version())?;
    let _guard = handlers::load_guard();
    let mut error = [0 as c_char; ERROR_BUFFER];
    let vfs_ptr = vfs.map_or(std::ptr::null(), Vfs::as_ptr);
    // SAFETY: `file` is NUL-terminated, `vfs_ptr` is null or a valid mjVFS that outlives the
    // call, and `error` is a writable buffer of the stated size (which fits in i32).
    let ptr = unsafe {
        mujoco_sys::mj_loadXML(
            file.as_ptr(),
            vfs_ptr,
            error.as_mut_ptr(),
            ERROR_BUFFER as i32,
        )
    };
    match NonNull::new(ptr) {
        Some(raw) => Ok(Model {
            raw: Arc::new(RawModel(raw)),
        }),
        None => {
            // MuJoCo writes a NUL-terminated message; force a terminator in case it did not.
            error[ERROR_BUFFER - 1] = 0;
            // SAFETY: the buffer is NUL-terminated (last byte set above).
            let text = unsafe { CStr::from_ptr(error.as_ptr()) }.to_string_lossy();
            let message = if text.trim().is_empty() {
                "mj_loadXML failed without a message".to_owned()
            } else {
                one_line(&text)
            };
            Err(MjError::Load {
                path_or_name: label.to_owned(),
                message,
            })
        }
    }
}
