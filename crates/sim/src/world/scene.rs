//! The simulated scene: the robot model with the ground of a [`Terrain`] put in.
//!
//! The robot file (`models/hrp2c/hrp2c.xml`) has no ground; a comment `<!-- TERRAIN -->` inside
//! its `<worldbody>` marks the place. [`scene_xml`] replaces that marker by the ground geoms and
//! [`load_scene`] compiles the result with MuJoCo.
//!
//! The ground is made of world geoms with `contype=0 conaffinity=1` (the robot's geoms have
//! `contype=1 conaffinity=0`), so everything of the robot can touch the ground but nothing of
//! the robot touches itself. Flat ground is one plane named [`GROUND_PLANE`]. Random terrain is
//! one box per plate (`plate_<i>`, top at the plate height), a flat run-out box before and after
//! the plates (`runout_start`, `runout_end`, top at 0), all standing on a plane
//! [`GROUND_DEPTH`] below the lowest plate: stepping off the side of the plates is a fall onto
//! that plane, not a fall into the void.

use std::borrow::Cow;
use std::fmt::Write as _;
use std::io::Read;
use std::path::{Path, PathBuf};

use crate::input::{self, InputError};
use crate::world::error::WorldError;
use crate::world::side::Feet;
use crate::world::terrain::{Terrain, PLATE_HALF_WIDTH, RUN_OUT_LENGTH};

/// The marker in the robot file that the ground replaces.
pub const TERRAIN_MARKER: &str = "<!-- TERRAIN -->";

/// Name of the ground plane (flat ground, or the plane under the plates).
pub const GROUND_PLANE: &str = "ground";

/// Names of the two sole geoms of the robot (right, left): the only geoms that may touch the
/// ground while the robot walks.
pub const SOLE_GEOMS: Feet<&str> = Feet {
    right: "RLEG_SOLE_BOX",
    left: "LLEG_SOLE_BOX",
};

/// How far the plane under the plates lies below the lowest plate top (m).
pub const GROUND_DEPTH: f64 = 0.2;

/// Half-size of the ground plane in x and y (m); it only matters for drawing.
const PLANE_HALF_SIZE: f64 = 50.0;

/// Contact attributes every ground geom carries.
const GROUND_CONTACT: &str = r#"contype="0" conaffinity="1" condim="3" friction="1 0.005 0.0001""#;

/// The robot model `models/hrp2c/hrp2c.xml`, built into the binary so that it runs without the
/// source tree.
pub const ROBOT_XML: &str = include_str!("../../../../models/hrp2c/hrp2c.xml");

/// Largest robot model file read \[bytes\].
pub const MAX_MODEL_BYTES: u64 = 16 << 20;

/// Which robot model a scene is built from.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum RobotModel {
    /// The built-in [`ROBOT_XML`].
    #[default]
    Embedded,
    /// A model file (`--model PATH`) with the same names and terrain marker.
    File(PathBuf),
}

impl std::fmt::Display for RobotModel {
    /// `--model PATH`, or `the built-in model`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RobotModel::Embedded => write!(f, "the built-in model"),
            RobotModel::File(path) => write!(f, "--model {}", path.display()),
        }
    }
}

/// Deepest nesting of `<include file=...>` in a `--model` file (an include of an include of
/// the model file is at depth 2).
pub const MAX_INCLUDE_DEPTH: usize = 8;

/// Most files a `--model` file may include, at every depth together.
pub const MAX_INCLUDES: usize = 64;

/// The files a model includes, as MuJoCo's virtual file system takes them: (file name, bytes).
pub type IncludedFiles = Vec<(String, Vec<u8>)>;

impl RobotModel {
    /// The MJCF text of the model.
    pub fn xml(&self) -> Result<Cow<'static, str>, WorldError> {
        match self {
            RobotModel::Embedded => Ok(Cow::Borrowed(ROBOT_XML)),
            RobotModel::File(path) => Ok(Cow::Owned(read_model_file(path)?)),
        }
    }

    /// The MJCF text of the model and the files its `<include file=...>` elements name, at
    /// every depth, read here so that MuJoCo reads nothing from the disk itself: a name is
    /// taken relative to the directory of the `--model` file (as MuJoCo does for a model file),
    /// each file must be a regular file of at most [`MAX_MODEL_BYTES`] (a FIFO or a device is
    /// refused without blocking), at most [`MAX_INCLUDE_DEPTH`] deep and [`MAX_INCLUDES`] in
    /// all. MuJoCo finds an included file by its name without the directory, so two different
    /// files of the same name are refused. Errors name the file and the include.
    pub fn source(&self) -> Result<(Cow<'static, str>, IncludedFiles), WorldError> {
        let xml = self.xml()?;
        let mut files = Vec::new();
        if let RobotModel::File(path) = self {
            let dir = path.parent().unwrap_or(Path::new(""));
            let mut seen = Vec::new();
            collect_includes(path, &xml, dir, 1, &mut seen, &mut files)?;
        }
        Ok((xml, files))
    }
}

/// Reads a model file (the `--model` file or one it includes): a regular file of at most
/// [`MAX_MODEL_BYTES`], UTF-8 text.
fn read_model_file(path: &Path) -> Result<String, InputError> {
    let io = |source| InputError::Io {
        path: path.to_owned(),
        source,
    };
    let file = input::open_regular(path)?;
    let mut bytes = Vec::new();
    file.take(MAX_MODEL_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    let refuse = |reason: String| InputError::InputFile {
        path: path.to_owned(),
        location: "file".into(),
        reason,
    };
    if bytes.len() as u64 > MAX_MODEL_BYTES {
        return Err(refuse(format!(
            "longer than the limit of {MAX_MODEL_BYTES} bytes"
        )));
    }
    String::from_utf8(bytes).map_err(|_| refuse("not UTF-8 text".into()))
}

/// Reads the files that the `<include file=...>` elements of `xml` (the text of the model
/// file `path`) name, at `depth` and below, into `files`; `seen` holds the path of each file
/// added (same order). See [`RobotModel::source`].
fn collect_includes(
    path: &Path,
    xml: &str,
    dir: &Path,
    depth: usize,
    seen: &mut Vec<PathBuf>,
    files: &mut IncludedFiles,
) -> Result<(), InputError> {
    use quick_xml::events::Event;
    let refuse = |location: String, reason: String| InputError::InputFile {
        path: path.to_owned(),
        location,
        reason,
    };
    let mut reader = quick_xml::Reader::from_str(xml);
    // Lenient, so that the scan stops only where MuJoCo's parser, which reads the whole
    // document before any include, fails too (mismatched end tags are its to name).
    reader.config_mut().check_end_names = false;
    loop {
        let element = match reader.read_event() {
            Ok(Event::Start(e) | Event::Empty(e)) => e,
            // Not well-formed: MuJoCo refuses the document, naming the error, before it reads
            // any include.
            Ok(Event::Eof) | Err(_) => return Ok(()),
            Ok(_) => continue,
        };
        if element.name().as_ref() != b"include" {
            continue;
        }
        let name = match element.try_get_attribute("file") {
            Ok(Some(attr)) => attr
                .unescape_value()
                .map_err(|e| refuse("<include>".into(), format!("bad file attribute: {e}")))?,
            // MuJoCo names what is missing.
            Ok(None) => continue,
            Err(e) => return Err(refuse("<include>".into(), format!("bad attributes: {e}"))),
        };
        let location = format!("<include file=\"{name}\">");
        if depth > MAX_INCLUDE_DEPTH {
            return Err(refuse(
                location,
                format!("includes nested deeper than {MAX_INCLUDE_DEPTH} levels"),
            ));
        }
        let included = dir.join(name.as_ref());
        let Some(file_name) = included
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
        else {
            return Err(refuse(location, "names no file".into()));
        };
        let canonical = crate::fsutil::canonical(&included);
        if let Some(i) = files.iter().position(|(n, _)| *n == file_name) {
            if seen[i] == canonical {
                // The same file again: MuJoCo decides whether it may be.
                continue;
            }
            return Err(refuse(
                location,
                format!(
                    "{} and {} have the same file name (MuJoCo finds included files by name)",
                    seen[i].display(),
                    canonical.display()
                ),
            ));
        }
        if files.len() == MAX_INCLUDES {
            return Err(refuse(
                location,
                format!("more than {MAX_INCLUDES} included files"),
            ));
        }
        let text = read_model_file(&included).map_err(|e| refuse(location, e.to_string()))?;
        seen.push(canonical);
        files.push((file_name, text.clone().into_bytes()));
        collect_includes(&included, &text, dir, depth + 1, seen, files)?;
    }
}

/// The ground geoms of `terrain` as MJCF `<geom>` elements (one per line).
pub fn ground_xml(terrain: &Terrain) -> String {
    let mut xml = String::new();
    if terrain.plates.is_empty() {
        push_plane(&mut xml, 0.0);
        return xml;
    }
    let bottom = terrain.min_height() - GROUND_DEPTH;
    push_plane(&mut xml, bottom);
    let first = terrain.plates[0].x_min;
    let last = terrain.plates[terrain.plates.len() - 1].x_max;
    push_box(
        &mut xml,
        "runout_start",
        first - RUN_OUT_LENGTH,
        first,
        0.0,
        bottom,
        0,
    );
    for (i, p) in terrain.plates.iter().enumerate() {
        push_box(
            &mut xml,
            &format!("plate_{i}"),
            p.x_min,
            p.x_max,
            p.height,
            bottom,
            i + 1,
        );
    }
    push_box(
        &mut xml,
        "runout_end",
        last,
        last + RUN_OUT_LENGTH,
        0.0,
        bottom,
        0,
    );
    xml
}

fn push_plane(xml: &mut String, z: f64) {
    // Writing to a String cannot fail.
    let _ = writeln!(
        xml,
        r#"<geom name="{GROUND_PLANE}" type="plane" pos="0 0 {z}" size="{s} {s} 0.1" rgba="0.35 0.45 0.55 1" {GROUND_CONTACT}/>"#,
        s = PLANE_HALF_SIZE
    );
}

/// A box covering `x` in `[x_min, x_max]`, `|y| <= PLATE_HALF_WIDTH`, `z` in `[bottom, top]`;
/// `shade` alternates the colour so that neighbouring plates can be told apart.
fn push_box(
    xml: &mut String,
    name: &str,
    x_min: f64,
    x_max: f64,
    top: f64,
    bottom: f64,
    shade: usize,
) {
    let grey = [0.55, 0.7][shade % 2];
    let _ = writeln!(
        xml,
        r#"<geom name="{name}" type="box" pos="{x} 0 {z}" size="{hx} {PLATE_HALF_WIDTH} {hz}" rgba="{grey} {grey} {grey} 1" {GROUND_CONTACT}/>"#,
        x = 0.5 * (x_min + x_max),
        z = 0.5 * (top + bottom),
        hx = 0.5 * (x_max - x_min),
        hz = 0.5 * (top - bottom),
    );
}

/// The scene text: `robot_xml` with its terrain marker replaced by the ground of `terrain`.
/// Errors if the marker is missing or appears more than once.
pub fn scene_xml(robot_xml: &str, terrain: &Terrain) -> Result<String, WorldError> {
    match robot_xml.matches(TERRAIN_MARKER).count() {
        1 => Ok(robot_xml.replacen(TERRAIN_MARKER, &ground_xml(terrain), 1)),
        found => Err(WorldError::TerrainMarker {
            marker: TERRAIN_MARKER,
            found,
        }),
    }
}

/// Largest magnitude of the model's gravity `<option gravity>` [m/s^2] (the bound of
/// `preview.g`); any direction, zero included.
pub const MAX_GRAVITY: f64 = 100.0;
/// Range of the model's physics step `<option timestep>` \[s\] (it must also divide
/// `preview.dt`).
pub const TIMESTEP_RANGE: [f64; 2] = [1e-5, 0.01];
/// Range of the model's constraint solver iterations per step `<option iterations>`.
pub const SOLVER_ITERATIONS_RANGE: [i32; 2] = [1, 1000];

/// The scene of `robot` on `terrain`, compiled by MuJoCo with the files the model includes
/// ([`RobotModel::source`]). Errors: the model file or a file it includes cannot be read
/// ([`WorldError::Input`]), has no terrain marker ([`WorldError::TerrainMarker`]), MuJoCo
/// rejects it ([`WorldError::Model`]), or one of its options is out of its bound
/// ([`check_options`]).
pub fn load_scene(robot: &RobotModel, terrain: &Terrain) -> Result<mujoco::Model, WorldError> {
    let (robot_xml, included) = robot.source()?;
    let xml = scene_xml(&robot_xml, terrain)?;
    let files: Vec<(&str, &[u8])> = included
        .iter()
        .map(|(name, bytes)| (name.as_str(), bytes.as_slice()))
        .collect();
    // MuJoCo knows the text only as a string: its errors name the model given.
    let model = mujoco::Model::from_xml_str_with_files(&xml, &files).map_err(|e| match e {
        mujoco::MjError::Load { message, .. } => mujoco::MjError::Load {
            path_or_name: robot.to_string(),
            message,
        },
        other => other,
    })?;
    check_options(&model).map_err(|(option, reason)| WorldError::ModelOption {
        model: robot.to_string(),
        option,
        reason,
    })?;
    Ok(model)
}

/// Checks the physics options of `model` against [`MAX_GRAVITY`], [`TIMESTEP_RANGE`] and
/// [`SOLVER_ITERATIONS_RANGE`]; the error names the option.
pub fn check_options(model: &mujoco::Model) -> Result<(), (&'static str, String)> {
    let g = model.gravity();
    let magnitude = g.iter().map(|v| v * v).sum::<f64>().sqrt();
    if magnitude.is_nan() || magnitude > MAX_GRAVITY {
        return Err((
            "gravity",
            format!("{g:?} m/s^2 has magnitude {magnitude:?}, more than {MAX_GRAVITY}"),
        ));
    }
    let dt = model.timestep();
    let [lo, hi] = TIMESTEP_RANGE;
    if !(lo..=hi).contains(&dt) {
        return Err((
            "timestep",
            format!("{dt:?} s is outside [{lo:?}, {hi:?}] s"),
        ));
    }
    let n = model.solver_iterations();
    let [lo, hi] = SOLVER_ITERATIONS_RANGE;
    if !(lo..=hi).contains(&n) {
        return Err(("iterations", format!("{n} is outside [{lo}, {hi}]")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_ground_is_one_plane_at_zero() {
        let xml = ground_xml(&Terrain::flat());
        assert_eq!(xml.lines().count(), 1);
        assert!(xml.contains(r#"type="plane" pos="0 0 0""#));
    }

    #[test]
    fn plates_become_boxes_between_two_run_outs() {
        let terrain = Terrain::random(0, 0.03, 0.3, 3).unwrap();
        let xml = ground_xml(&terrain);
        let names: Vec<&str> = xml.lines().map(|l| l.split('"').nth(1).unwrap()).collect();
        assert_eq!(
            names,
            [
                GROUND_PLANE,
                "runout_start",
                "plate_0",
                "plate_1",
                "plate_2",
                "runout_end"
            ]
        );
    }

    #[test]
    fn model_options_out_of_their_bounds_are_named() {
        let with = |option: &str| {
            let xml = format!(
                r#"<mujoco><option {option}/><worldbody><body><freejoint/><geom size="0.1"/></body></worldbody></mujoco>"#
            );
            check_options(&mujoco::Model::from_xml_str(&xml).unwrap()).map_err(|(o, _)| o)
        };
        assert_eq!(with(r#"gravity="0 0 -9.81""#), Ok(()));
        assert_eq!(with(r#"gravity="0 0 9.81""#), Ok(()));
        assert_eq!(with(r#"gravity="0 0 0""#), Ok(()));
        assert_eq!(with(r#"gravity="0 0 -1e30""#), Err("gravity"));
        assert_eq!(with(r#"gravity="80 0 -80""#), Err("gravity"));
        assert_eq!(with(r#"timestep="0.001""#), Ok(()));
        assert_eq!(with(r#"timestep="0.02""#), Err("timestep"));
        assert_eq!(with(r#"timestep="1e-6""#), Err("timestep"));
        assert_eq!(with(r#"iterations="1000""#), Ok(()));
        assert_eq!(with(r#"iterations="100000""#), Err("iterations"));
        assert_eq!(with(r#"iterations="0""#), Err("iterations"));
        // The robot's own model is within every bound.
        let robot = load_scene(&RobotModel::Embedded, &Terrain::flat()).unwrap();
        assert_eq!(check_options(&robot), Ok(()));
    }

    #[test]
    fn the_marker_must_appear_exactly_once() {
        let flat = Terrain::flat();
        assert!(scene_xml("<mujoco/>", &flat).is_err());
        let twice = format!("{TERRAIN_MARKER}{TERRAIN_MARKER}");
        assert!(scene_xml(&twice, &flat).is_err());
        let once = scene_xml(&format!("<a>{TERRAIN_MARKER}</a>"), &flat).unwrap();
        assert!(once.starts_with("<a><geom name=\"ground\""));
    }
}
