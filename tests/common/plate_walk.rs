//! A walk on level plates with one plate raised or lowered (`sim --terrain plate`), run in the
//! test process with every control cycle recorded, as `sim`'s observers see it.

use std::sync::atomic::AtomicBool;

use mujoco::Data;
use sim::config::{Variant, WalkConfig};
use sim::run::walk::{
    prepare, CycleRecord, ObserverError, TerrainSpec, WalkEvent, WalkObserver, WalkResult, WalkSpec,
};
use sim::world::scene::RobotModel;

/// Records every control cycle.
#[derive(Default)]
struct Cycles(Vec<CycleRecord>);

impl WalkObserver for Cycles {
    fn cycle(&mut self, _: &Data, record: &CycleRecord) -> Result<(), ObserverError> {
        self.0.push(*record);
        Ok(())
    }
    fn event(&mut self, _: f64, _: &WalkEvent) -> Result<(), ObserverError> {
        Ok(())
    }
}

/// Walks the tau variant with `config` over level plates with plate `index` at `height` \[m\],
/// and returns every cycle's record and the result.
pub fn plate_walk(
    index: usize,
    height: f64,
    config: &WalkConfig,
) -> (Vec<CycleRecord>, WalkResult) {
    let walk = prepare(&WalkSpec {
        terrain: TerrainSpec::Plate { index, height },
        config: config.clone(),
        variant: Variant::Tau,
        model: RobotModel::Embedded,
    })
    .unwrap();
    let mut cycles = Cycles::default();
    let result = walk.run(&mut cycles, &AtomicBool::new(false)).unwrap();
    (cycles.0, result)
}
