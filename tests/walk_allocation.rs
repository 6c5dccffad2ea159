//! The closed loop allocates nothing per control cycle: measurement, eq. (29), the two-axis
//! pattern with resets and tau adjust, foot targets, CoM solve, IK and the physics steps, over a
//! whole walk on ±30 mm plates with the support polygon's auxiliary ZMP (Section II.B) and the
//! wait for a late foot (`[late_foot]`, its catch-up reset included) on; and
//! a walk on flat ground with external forces (a push and a sustained force profile applied at
//! their points, the force estimated and fed into `paux`, Section II.A; the forces bring resets
//! and tau adjust there too); and a walk steered by velocity commands (forward, turning,
//! side-stepping, stopped by the timeout: every re-plan of the footsteps and rewrite of the
//! reference ZMP happens inside the counted cycles). Allocations are counted by dhat's global
//! allocator; one test function in this binary, as dhat requires.
#![forbid(unsafe_code)]

use std::sync::atomic::AtomicBool;

use mujoco::Data;
use sim::config::commands::{CommandScript, TimedCommand};
use sim::config::{LateFootConfig, SupportPolygonConfig, Variant, WalkConfig};
use sim::run::outcome::Outcome;
use sim::run::walk::{
    prepare, CycleRecord, ObserverError, TerrainSpec, WalkEvent, WalkObserver, WalkResult, WalkSpec,
};
use sim::world::scene::RobotModel;

#[global_allocator]
static ALLOC: dhat::Alloc = dhat::Alloc;

/// Records the number of heap blocks allocated so far at every cycle, into preallocated space.
struct BlockCounter(Vec<u64>);

impl WalkObserver for BlockCounter {
    fn cycle(&mut self, _: &Data, _: &CycleRecord) -> Result<(), ObserverError> {
        if self.0.len() < self.0.capacity() {
            self.0.push(dhat::HeapStats::get().total_blocks);
        }
        Ok(())
    }
    fn event(&mut self, _: f64, _: &WalkEvent) -> Result<(), ObserverError> {
        Ok(())
    }
}

fn main() {
    let _profiler = dhat::Profiler::builder().testing().build();
    let plates = TerrainSpec::Random {
        seed: 0,
        amplitude: 0.03,
    };
    let polygon = WalkConfig {
        support_polygon: SupportPolygonConfig {
            enabled: true,
            ..Default::default()
        },
        late_foot: LateFootConfig {
            enabled: true,
            rate: 0.5,
            catch_up: true,
            ..Default::default()
        },
        ..Default::default()
    };
    let result = the_control_loop_allocates_nothing_per_cycle(plates, polygon);
    assert_eq!(result.outcome, Outcome::Walked);
    println!("the_control_loop_allocates_nothing_per_cycle: ok");
    let mut forces = WalkConfig::default();
    forces.push.enabled = true;
    forces.push.step = 4;
    forces.external_force.enabled = true;
    forces.external_force.profile = vec![[0.0, 0.0, 0.0], [2.0, 20.0, -10.0], [4.0, 0.0, 10.0]];
    forces.force_compensation.enabled = true;
    // The estimated force fed back with tau adjust can make this walk fall (as the regression's
    // estimated 50 N walk with tau adjust does): what matters here is that the push and the
    // force acted, and were estimated, within the cycles counted.
    let result = the_control_loop_allocates_nothing_per_cycle(TerrainSpec::Flat, forces);
    let push = result.disturbance.push.expect("a push was configured");
    assert!(push.applied && push.end_time.is_some(), "{push:?}");
    let force = result
        .disturbance
        .external_force
        .expect("a force was configured");
    assert!(force.impulse.iter().any(|i| i.abs() > 0.0), "{force:?}");
    println!("the_control_loop_allocates_nothing_per_cycle with external forces: ok");
    let mut steered = WalkConfig {
        commands: Some(CommandScript {
            timeout: 0.5,
            end: 14.0,
            commands: vec![
                command(0.0, 0.3, 0.0, 0.0),
                command(4.1, 0.1, 0.0, 0.3),
                command(8.3, 0.0, -0.08, -0.2),
            ],
        }),
        ..Default::default()
    };
    // At most 30 steps: the timeout stops the walk before.
    steered.plan.steps = 30;
    let result = the_control_loop_allocates_nothing_per_cycle(TerrainSpec::Flat, steered);
    assert_eq!(result.outcome, Outcome::Walked);
    assert!(result.steps_completed >= 15, "{}", result.steps_completed);
    println!("the_control_loop_allocates_nothing_per_cycle steered by commands: ok");
}

fn command(t: f64, vx: f64, vy: f64, yaw_rate: f64) -> TimedCommand {
    TimedCommand {
        t,
        vx,
        vy,
        yaw_rate,
    }
}

/// Runs the walk and checks that its control cycles allocated nothing; returns its result.
fn the_control_loop_allocates_nothing_per_cycle(
    terrain: TerrainSpec,
    config: WalkConfig,
) -> WalkResult {
    let walk = prepare(&WalkSpec {
        terrain,
        config,
        variant: Variant::Tau,
        model: RobotModel::Embedded,
    })
    .unwrap();
    let mut counter = BlockCounter(Vec::with_capacity(10_000));
    let stop = AtomicBool::new(false);
    let result = walk.run(&mut counter, &stop).unwrap();
    // A steered walk on flat ground walks without resets; the others exercise them.
    assert!(
        result.resets > 0 || walk.config.commands.is_some(),
        "the walk exercised resets and tau adjust"
    );
    let cycles = counter.0.len();
    assert!(cycles > 1000, "{cycles} cycles recorded");
    let during = counter.0[cycles - 1] - counter.0[0];
    assert_eq!(during, 0, "heap allocations during {cycles} control cycles");
    result
}
