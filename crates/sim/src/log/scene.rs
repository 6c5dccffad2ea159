//! The scene entities of the log: the terrain, the robot's geometry (locked to its body
//! frames) and the per-cycle markers (CoM, ZMPs, support polygon, footstep targets).

use mujoco::GeomType;

use super::foxglove::*;
use super::frames::rotate;
use super::record::{ForceArrow, StateRecord};
use super::urdf::decimal_f64;
use crate::world::terrain::{Terrain, PLATE_HALF_WIDTH, RUN_OUT_LENGTH};

/// Sole size (length, width) of the robot (models/hrp2c/ROBOT.md: 0.24 m x 0.14 m), for the footstep boxes.
const SOLE_SIZE: [f64; 2] = [0.24, 0.14];

/// Height of the ground markers above the ground, so they are not hidden inside it (m).
const GROUND_MARKER_LIFT: f64 = 0.002;

/// Depth of the terrain boxes below the lowest plate (m).
const TERRAIN_BASE_DEPTH: f64 = 0.05;

/// Length of a force arrow per newton (m/N), and its bounds (m): 50 N is 0.2 m.
const ARROW_PER_NEWTON: f64 = 0.004;
const ARROW_LENGTH: [f64; 2] = [0.1, 1.0];

/// The terrain as boxes: every plate from a common base up to its height, plus the flat
/// run-outs (or one flat slab for flat ground).
pub fn terrain_scene(terrain: &Terrain) -> SceneUpdate {
    let base = terrain.min_height() - TERRAIN_BASE_DEPTH;
    let mut strips: Vec<(f64, f64, f64)> = Vec::new();
    match (terrain.plates.first(), terrain.plates.last()) {
        (Some(first), Some(last)) => {
            strips.push((first.x_min - RUN_OUT_LENGTH, first.x_min, 0.0));
            strips.extend(terrain.plates.iter().map(|p| (p.x_min, p.x_max, p.height)));
            strips.push((last.x_max, last.x_max + RUN_OUT_LENGTH, 0.0));
        }
        _ => strips.push((-RUN_OUT_LENGTH, RUN_OUT_LENGTH, 0.0)),
    }
    let cubes = strips
        .iter()
        .enumerate()
        .map(|(i, &(x0, x1, top))| {
            let shade = if i % 2 == 0 { 0.55 } else { 0.45 };
            Cube {
                pose: Pose::at([0.5 * (x0 + x1), 0.0, 0.5 * (top + base)]),
                size: [x1 - x0, 2.0 * PLATE_HALF_WIDTH, top - base].into(),
                color: Color::new(shade, shade, shade + 0.05, 1.0),
            }
        })
        .collect();
    SceneUpdate::one(SceneEntity {
        cubes,
        ..SceneEntity::new("terrain", "world", Time::ZERO, false)
    })
}

/// The per-cycle markers, all in frame `world`; ground markers at the terrain height. Before
/// the controller runs (no [`StateRecord::t_control`]) only the measured ones: CoM, ZMP and
/// support polygon. In a walk with external forces ([`StateRecord::forces`]), the entity
/// `external_force` holds an arrow per force acting (none when none acts, so the arrow goes
/// away when the force ends).
pub fn marker_scene(terrain: &Terrain, stamp: Time, s: &StateRecord) -> SceneUpdate {
    let on_ground = |p: [f64; 2]| [p[0], p[1], terrain.height_at(p[0]) + GROUND_MARKER_LIFT];
    let ball = |c: [f64; 3], d: f64, color: Color| Sphere {
        pose: Pose::at(c),
        size: [d, d, d].into(),
        color,
    };
    let disc = |p: [f64; 2], d: f64, color: Color| Sphere {
        pose: Pose::at(on_ground(p)),
        size: [d, d, 0.004].into(),
        color,
    };
    let entity = |id: &'static str| SceneEntity::new(id, "world", stamp, false);
    let control = s.t_control.is_some();
    let mut com = SceneEntity {
        spheres: vec![ball(s.com, 0.06, Color::new(0.9, 0.1, 0.1, 1.0))],
        ..entity("com")
    };
    let mut zmp = SceneEntity {
        spheres: vec![disc(s.zmp, 0.04, Color::new(0.1, 0.8, 0.1, 1.0))],
        ..entity("zmp")
    };
    if control {
        com.spheres.push(ball(
            [s.com_ref[0], s.com_ref[1], s.com[2]],
            0.04,
            Color::new(0.9, 0.5, 0.5, 0.6),
        ));
        zmp.spheres.extend([
            disc(s.zmp_expected, 0.035, Color::new(1.0, 0.6, 0.0, 1.0)),
            disc(s.zmp_ref, 0.03, Color::new(0.1, 0.3, 1.0, 1.0)),
        ]);
    }
    let polygon = &s.support_polygon[..s.support_polygon_len];
    let support = SceneEntity {
        lines: vec![Line {
            line_type: LINE_LOOP,
            pose: Pose::at([0.0; 3]),
            thickness: 0.006,
            scale_invariant: false,
            points: polygon.iter().map(|&p| on_ground(p).into()).collect(),
            color: Color::new(0.2, 0.6, 1.0, 1.0),
            colors: &[],
            indices: &[],
        }],
        ..entity("support_polygon")
    };
    let mut entities = vec![com, zmp, support];
    if let Some(forces) = &s.forces {
        let colors = [
            Color::new(0.9, 0.1, 0.9, 1.0),
            Color::new(1.0, 0.45, 0.0, 1.0),
        ];
        entities.push(SceneEntity {
            arrows: forces
                .iter()
                .zip(colors)
                .filter_map(|(f, color)| f.as_ref().and_then(|f| force_arrow(f, color)))
                .collect(),
            ..entity("external_force")
        });
    }
    if control {
        entities.push(SceneEntity {
            cubes: s
                .footholds
                .iter()
                .map(|(_, &f)| Cube {
                    pose: Pose::at([f[0], f[1], f[2] + GROUND_MARKER_LIFT]),
                    size: [SOLE_SIZE[0], SOLE_SIZE[1], 0.004].into(),
                    color: Color::new(1.0, 0.9, 0.2, 0.5),
                })
                .collect(),
            ..entity("footholds")
        });
    }
    SceneUpdate {
        deletions: &[],
        entities,
    }
}

/// An arrow that ends at the point of application of `f` and points along the force, its
/// length growing with the force ([`ARROW_PER_NEWTON`]); `None` for a zero force.
fn force_arrow(f: &ForceArrow, color: Color) -> Option<Arrow> {
    let v = nalgebra::Vector3::from(f.force);
    let magnitude = v.norm();
    if magnitude.is_nan() || magnitude <= 0.0 {
        return None;
    }
    let length = (magnitude * ARROW_PER_NEWTON).clamp(ARROW_LENGTH[0], ARROW_LENGTH[1]);
    let direction = v / magnitude;
    let rotation = nalgebra::UnitQuaternion::rotation_between(&nalgebra::Vector3::x(), &direction)
        .unwrap_or_else(|| {
            // Opposite to +x: half a turn about z.
            nalgebra::UnitQuaternion::from_axis_angle(
                &nalgebra::Vector3::z_axis(),
                std::f64::consts::PI,
            )
        });
    let tail = nalgebra::Vector3::from(f.point) - direction * length;
    let head = 0.25 * length;
    Some(Arrow {
        pose: Pose::new(
            [tail.x, tail.y, tail.z],
            [rotation.w, rotation.i, rotation.j, rotation.k],
        ),
        shaft_length: length - head,
        shaft_diameter: 0.02,
        head_length: head,
        head_diameter: 0.05,
        color,
    })
}

/// The robot's geoms as one scene entity per body, locked to the body frame.
pub fn robot_geometry_scene(model: &mujoco::Model, names: &[String]) -> SceneUpdate {
    let mut entities: Vec<SceneEntity> = names
        .iter()
        .map(|name| SceneEntity::new(name.clone(), name.clone(), Time::ZERO, true))
        .collect();
    for g in 0..model.ngeom() {
        let body = usize::try_from(model.geom_bodyid()[g]).unwrap_or(0);
        if body == 0 {
            continue;
        }
        let [r, gr, b, a] = model.geom_rgba()[g].map(decimal_f64);
        let color = Color::new(r, gr, b, a);
        let (pos, quat, size) = (
            model.geom_pos()[g],
            model.geom_quat()[g],
            model.geom_size()[g],
        );
        let pose = Pose::new(pos, quat);
        let e = &mut entities[body];
        match model.geom_type_of(g) {
            Some(GeomType::Box) => e.cubes.push(Cube {
                pose,
                size: [2.0 * size[0], 2.0 * size[1], 2.0 * size[2]].into(),
                color,
            }),
            Some(GeomType::Sphere) => e.spheres.push(Sphere {
                pose,
                size: [2.0 * size[0]; 3].into(),
                color,
            }),
            Some(GeomType::Ellipsoid) => e.spheres.push(Sphere {
                pose,
                size: [2.0 * size[0], 2.0 * size[1], 2.0 * size[2]].into(),
                color,
            }),
            Some(GeomType::Cylinder) => e.cylinders.push(Cylinder::new(pose, size, color)),
            Some(GeomType::Capsule) => {
                e.cylinders.push(Cylinder::new(pose, size, color));
                for end in [-size[1], size[1]] {
                    let offset = rotate(quat, [0.0, 0.0, end]);
                    e.spheres.push(Sphere {
                        pose: Pose::new(
                            [pos[0] + offset[0], pos[1] + offset[1], pos[2] + offset[2]],
                            quat,
                        ),
                        size: [2.0 * size[0]; 3].into(),
                        color,
                    });
                }
            }
            _ => {}
        }
    }
    entities.retain(|e| !(e.cubes.is_empty() && e.spheres.is_empty() && e.cylinders.is_empty()));
    SceneUpdate {
        deletions: &[],
        entities,
    }
}
