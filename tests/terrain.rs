//! The random terrain of docs/method.md#closed-loop: plates 0.30 m long with heights uniform in [-a, +a]
//! from a seeded portable generator, plate 0 at 0, and its MuJoCo ground geoms.
#![forbid(unsafe_code)]

use mujoco::{GeomType, ObjType};
use sim::world::scene::{load_scene, RobotModel, GROUND_PLANE};
use sim::world::terrain::{Terrain, MAX_AMPLITUDE, MAX_PLATES, PLATE_HALF_WIDTH};
use sim::SimError;

const STEP: f64 = 0.30;

#[test]
fn the_same_seed_gives_the_same_plates() {
    let a = Terrain::random(42, 0.03, STEP, 50).unwrap();
    let b = Terrain::random(42, 0.03, STEP, 50).unwrap();
    assert_eq!(a, b);
    let bits = |t: &Terrain| {
        t.plates
            .iter()
            .map(|p| p.height.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
    let c = Terrain::random(43, 0.03, STEP, 50).unwrap();
    assert_ne!(bits(&a), bits(&c), "another seed gives other heights");
    assert_eq!(a.seed, Some(42));
    assert_eq!(a.amplitude, 0.03);
}

/// Golden values recorded from this implementation (ChaCha8Rng::seed_from_u64(0), one
/// `random_range(-a..=a)` per plate after plate 0). They guard the promise "same seed, same
/// terrain on every machine": a change of generator, of draw order or of the rand version's
/// float sampling shows up here.
#[test]
fn seed_0_heights_are_stable() {
    let t = Terrain::random(0, 0.03, STEP, 4).unwrap();
    let heights: Vec<f64> = t.plates.iter().map(|p| p.height).collect();
    assert_eq!(heights, GOLDEN_SEED_0);
}

const GOLDEN_SEED_0: [f64; 4] = [
    0.0,
    0.0125445249255937,
    -0.0020446966626233923,
    0.011948594560483902,
];

#[test]
fn heights_stay_within_the_amplitude_and_fill_it() {
    let a = 0.03;
    let t = Terrain::random(7, a, STEP, 2000).unwrap();
    let h: Vec<f64> = t.plates[1..].iter().map(|p| p.height).collect();
    assert!(h.iter().all(|&x| (-a..=a).contains(&x)));
    // Uniform on [-a, a]: mean 0 (sd a / sqrt(3 n)), extremes near +-a, a quarter in each quarter.
    let n = h.len() as f64;
    let mean = h.iter().sum::<f64>() / n;
    assert!(mean.abs() < 4.0 * a / (3.0 * n).sqrt(), "mean {mean}");
    assert!(h.iter().cloned().fold(f64::MAX, f64::min) < -0.99 * a);
    assert!(h.iter().cloned().fold(f64::MIN, f64::max) > 0.99 * a);
    let low_quarter = h.iter().filter(|&&x| x < -0.5 * a).count() as f64 / n;
    assert!((low_quarter - 0.25).abs() < 0.04, "{low_quarter}");
}

#[test]
fn plate_0_is_level_and_every_footstep_lands_mid_plate() {
    for seed in 0..20 {
        let t = Terrain::random(seed, 0.03, STEP, 12).unwrap();
        assert_eq!(t.plates[0].height, 0.0);
        for (i, p) in t.plates.iter().enumerate() {
            let foot = i as f64 * STEP;
            assert!((0.5 * (p.x_min + p.x_max) - foot).abs() < 1e-12);
            assert!((p.x_max - p.x_min - STEP).abs() < 1e-12);
            assert_eq!(t.height_at(foot), p.height);
            // A 0.24 m sole centred on the footstep stays on the plate.
            assert_eq!(t.height_at(foot - 0.12), p.height);
            assert_eq!(t.height_at(foot + 0.12), p.height);
        }
        // Flat run-outs before and after.
        assert_eq!(t.height_at(-0.2), 0.0);
        assert_eq!(t.height_at(12.0 * STEP), 0.0);
    }
}

#[test]
fn bad_parameters_are_errors() {
    for a in [
        -0.01,
        f64::NAN,
        f64::INFINITY,
        f64::MAX,
        1e20,
        MAX_AMPLITUDE * 1.01,
    ] {
        let err = SimError::from(Terrain::random(0, a, STEP, 5).unwrap_err());
        assert!(matches!(err, SimError::Terrain(_)), "amplitude {a}: {err}");
    }
    for l in [0.0, -0.3, f64::NAN, f64::INFINITY] {
        assert!(Terrain::random(0, 0.03, l, 5).is_err(), "plate length {l}");
    }
    assert!(Terrain::random(0, 0.03, STEP, 0).is_err());
    assert!(Terrain::random(0, 0.03, STEP, MAX_PLATES + 1).is_err());
    assert!(Terrain::random(0, MAX_AMPLITUDE, STEP, MAX_PLATES).is_ok());
}

#[test]
fn the_scene_has_one_box_per_plate_with_its_top_at_the_plate_height() {
    let t = Terrain::random(5, 0.03, STEP, 8).unwrap();
    let model = load_scene(&RobotModel::Embedded, &t).unwrap();
    for (i, p) in t.plates.iter().enumerate() {
        let g = model.name2id(ObjType::Geom, &format!("plate_{i}")).unwrap();
        assert_eq!(model.geom_type_of(g), Some(GeomType::Box));
        assert_eq!(model.geom_bodyid()[g], 0, "plates belong to the world");
        let pos = model.geom_pos()[g];
        let size = model.geom_size()[g];
        assert!((pos[2] + size[2] - p.height).abs() < 1e-9, "plate {i} top");
        assert!(
            pos[2] - size[2] < -0.03 - 0.1,
            "plate {i} reaches well below -a"
        );
        assert!(
            (pos[0] - size[0] - p.x_min).abs() < 1e-9 && (pos[0] + size[0] - p.x_max).abs() < 1e-9
        );
        assert!((size[1] - PLATE_HALF_WIDTH).abs() < 1e-12);
    }
    for name in ["runout_start", "runout_end"] {
        let g = model.name2id(ObjType::Geom, name).unwrap();
        let top = model.geom_pos()[g][2] + model.geom_size()[g][2];
        assert!(top.abs() < 1e-9, "{name} top {top}");
    }
    let flat = load_scene(&RobotModel::Embedded, &Terrain::flat()).unwrap();
    let g = flat.name2id(ObjType::Geom, GROUND_PLANE).unwrap();
    assert_eq!(flat.geom_type_of(g), Some(GeomType::Plane));
    assert!(flat.name2id(ObjType::Geom, "plate_0").is_err());
}
