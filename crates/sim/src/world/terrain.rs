//! The ground the robot walks on: flat, a row of flat plates of random height (the paper's
//! Section VI), or level plates with one of them at a given height (a single touchdown error:
//! a lower plate makes the foot land late, a higher one early).
//!
//! Plate `i` covers `x` in `[(i - 0.5) L, (i + 0.5) L]` for a plate length `L` equal to the step
//! length, so footstep `i` (at `x = i L`) lands in the middle of plate `i` and the only
//! disturbance the controller meets is the touchdown height error. Plate 0 carries the initial
//! stance and is at height 0. Before plate 0 and after the last plate the ground is flat at
//! height 0 (run-outs of [`RUN_OUT_LENGTH`]), so the robot never walks off an edge. Every plate
//! spans `y` in `[-PLATE_HALF_WIDTH, PLATE_HALF_WIDTH]`, wide enough for both feet.
//!
//! The heights come from `rand_chacha::ChaCha8Rng::seed_from_u64(seed)`: ChaCha8 is a portable
//! generator, so the same seed gives the same plates on every machine (for the `rand` /
//! `rand_chacha` versions pinned in `Cargo.lock`).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Largest plate height amplitude \[m\].
pub const MAX_AMPLITUDE: f64 = 0.2;

/// Largest plate length \[m\].
pub const MAX_PLATE_LENGTH: f64 = 1.0;

/// Largest number of plates.
pub const MAX_PLATES: usize = 10_000;

/// A terrain that cannot be built.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum TerrainError {
    #[error("plate height amplitude must be in [0, {MAX_AMPLITUDE}] m, got {0}")]
    Amplitude(f64),
    #[error("plate length must be in (0, {MAX_PLATE_LENGTH}] m, got {0}")]
    PlateLength(f64),
    #[error("plate count must be in [1, {MAX_PLATES}], got {0}")]
    PlateCount(usize),
    #[error("plate height must be in [-{MAX_AMPLITUDE}, {MAX_AMPLITUDE}] m, got {0}")]
    PlateHeight(f64),
    #[error(
        "plate index must be in [1, {last}] (plate 0 carries the initial stance), got {index}"
    )]
    PlateIndex { index: usize, last: usize },
}

/// Half of the plate width across the walking direction (m).
pub const PLATE_HALF_WIDTH: f64 = 0.5;

/// Length of the flat run-outs before the first and after the last plate (m).
pub const RUN_OUT_LENGTH: f64 = 5.0;

/// One flat plate: top surface at `height` for `x` in `[x_min, x_max)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plate {
    pub x_min: f64,
    pub x_max: f64,
    pub height: f64,
}

/// The terrain of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Terrain {
    /// The plates in walking order; empty for flat ground.
    pub plates: Vec<Plate>,
    /// The amplitude `a` the heights were drawn with (0 for flat ground).
    pub amplitude: f64,
    /// The seed of the heights (`None` for flat ground).
    pub seed: Option<u64>,
}

/// A plate height amplitude \[m\] in `[0, MAX_AMPLITUDE]` (finite), or
/// [`TerrainError::Amplitude`].
pub fn check_amplitude(amplitude: f64) -> Result<(), TerrainError> {
    if amplitude.is_finite() && (0.0..=MAX_AMPLITUDE).contains(&amplitude) {
        Ok(())
    } else {
        Err(TerrainError::Amplitude(amplitude))
    }
}

impl Terrain {
    /// Flat ground at height 0 everywhere.
    pub fn flat() -> Terrain {
        Terrain {
            plates: Vec::new(),
            amplitude: 0.0,
            seed: None,
        }
    }

    /// `plate_count` plates of length `plate_length`; plate 0 at height 0, every other plate's
    /// height drawn independently and uniformly in `[-amplitude, +amplitude]` (one draw per plate,
    /// in order, from `ChaCha8Rng::seed_from_u64(seed)`).
    ///
    /// Errors: `amplitude` outside `[0, MAX_AMPLITUDE]`, `plate_length` outside
    /// `(0, MAX_PLATE_LENGTH]`, `plate_count` outside `[1, MAX_PLATES]`.
    pub fn random(
        seed: u64,
        amplitude: f64,
        plate_length: f64,
        plate_count: usize,
    ) -> Result<Terrain, TerrainError> {
        check_amplitude(amplitude)?;
        if !(plate_length.is_finite() && plate_length > 0.0 && plate_length <= MAX_PLATE_LENGTH) {
            return Err(TerrainError::PlateLength(plate_length));
        }
        if !(1..=MAX_PLATES).contains(&plate_count) {
            return Err(TerrainError::PlateCount(plate_count));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let plates = (0..plate_count)
            .map(|i| {
                let height = if i == 0 {
                    0.0
                } else {
                    rng.random_range(-amplitude..=amplitude)
                };
                // (i - 0.5) and (i + 0.5) are exact, so neighbouring plates share their edge.
                Plate {
                    x_min: (i as f64 - 0.5) * plate_length,
                    x_max: (i as f64 + 0.5) * plate_length,
                    height,
                }
            })
            .collect();
        Ok(Terrain {
            plates,
            amplitude,
            seed: Some(seed),
        })
    }

    /// `plate_count` level plates of length `plate_length` (as [`Terrain::random`] lays them),
    /// all at height 0 but plate `index`, at `height`. The terrain's `amplitude` is
    /// `|height|` and it has no seed.
    ///
    /// Errors: `height` outside `[-MAX_AMPLITUDE, MAX_AMPLITUDE]`, `index` 0 (the initial
    /// stance) or past the last plate, and the errors of [`Terrain::random`].
    pub fn one_plate(
        index: usize,
        height: f64,
        plate_length: f64,
        plate_count: usize,
    ) -> Result<Terrain, TerrainError> {
        if !(height.is_finite() && height.abs() <= MAX_AMPLITUDE) {
            return Err(TerrainError::PlateHeight(height));
        }
        let mut terrain = Terrain::random(0, 0.0, plate_length, plate_count)?;
        let last = plate_count - 1;
        match terrain.plates.get_mut(index) {
            Some(plate) if index >= 1 => plate.height = height + 0.0,
            _ => return Err(TerrainError::PlateIndex { index, last }),
        }
        terrain.amplitude = height.abs();
        terrain.seed = None;
        Ok(terrain)
    }

    /// Height of the ground at `x`: the height of the plate containing `x`, 0 on the run-outs and
    /// on flat ground (also for a non-finite `x`, which lies on no plate).
    pub fn height_at(&self, x: f64) -> f64 {
        self.plates
            .iter()
            .find(|p| p.x_min <= x && x < p.x_max)
            .map_or(0.0, |p| p.height)
    }

    /// Lowest surface height of the terrain (0 for flat ground).
    pub fn min_height(&self) -> f64 {
        self.plates.iter().map(|p| p.height).fold(0.0, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_amplitude_gives_flat_plates() {
        let t = Terrain::random(7, 0.0, 0.3, 5).unwrap();
        assert!(t.plates.iter().all(|p| p.height == 0.0));
    }

    #[test]
    fn one_plate_lies_at_its_height_and_the_rest_level() {
        let t = Terrain::one_plate(2, -0.04, 0.3, 5).unwrap();
        let heights: Vec<f64> = t.plates.iter().map(|p| p.height).collect();
        assert_eq!(heights, [0.0, 0.0, -0.04, 0.0, 0.0]);
        assert_eq!(t.height_at(0.6), -0.04);
        assert_eq!((t.amplitude, t.seed), (0.04, None));
        assert_eq!(
            Terrain::one_plate(0, -0.04, 0.3, 5),
            Err(TerrainError::PlateIndex { index: 0, last: 4 })
        );
        assert!(Terrain::one_plate(5, -0.04, 0.3, 5).is_err());
        for h in [f64::NAN, -0.21, f64::INFINITY] {
            assert!(matches!(
                Terrain::one_plate(1, h, 0.3, 5),
                Err(TerrainError::PlateHeight(_))
            ));
        }
    }

    #[test]
    fn plates_tile_the_walking_direction() {
        let t = Terrain::random(1, 0.03, 0.3, 4).unwrap();
        for (i, w) in t.plates.windows(2).enumerate() {
            assert_eq!(w[0].x_max, w[1].x_min, "gap after plate {i}");
        }
        assert!((t.plates[0].x_min + 0.15).abs() < 1e-15);
        assert!((t.plates[3].x_max - 1.05).abs() < 1e-12);
    }

    #[test]
    fn height_at_finds_the_plate_and_the_run_outs() {
        let t = Terrain::random(3, 0.03, 0.3, 4).unwrap();
        for (i, p) in t.plates.iter().enumerate() {
            assert_eq!(t.height_at(i as f64 * 0.3), p.height);
        }
        assert_eq!(t.height_at(-1.0), 0.0);
        assert_eq!(t.height_at(2.0), 0.0);
        assert_eq!(t.height_at(f64::NAN), 0.0);
        assert_eq!(Terrain::flat().height_at(0.42), 0.0);
    }
}
