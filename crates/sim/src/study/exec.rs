//! The executor of a study: runs in parallel on a rayon pool, each deterministic, so that the
//! results do not depend on the number of threads, the machine or the order in which runs
//! finish. Progress is reported to a [`Progress`] observer; nothing here prints.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use super::error::StudyError;
use super::plan::RunSpec;
use super::table::RunResult;
use crate::run::walk::WalkResult;
use crate::SimError;

/// Largest number of worker threads.
pub const MAX_JOBS: usize = 256;

/// Stack size of the worker threads: a walk keeps its controller on the stack.
const WORKER_STACK: usize = 8 << 20;

/// What an executor reports while it runs; called from the worker threads.
pub trait Progress: Sync {
    /// Run `spec` ended: with `result`, or `None` when it was stopped before its end (it is then
    /// left out of the results).
    fn run_ended(&self, spec: &RunSpec, result: Option<&RunResult>);
}

/// A [`Progress`] that ignores everything.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoProgress;

impl Progress for NoProgress {
    fn run_ended(&self, _: &RunSpec, _: Option<&RunResult>) {}
}

/// A pool of `jobs` worker threads (all cores for `None`), at most [`MAX_JOBS`].
pub fn pool(jobs: Option<usize>) -> Result<rayon::ThreadPool, StudyError> {
    if let Some(j) = jobs.filter(|&j| j == 0 || j > MAX_JOBS) {
        return Err(StudyError::Invalid {
            field: "jobs",
            reason: format!("{j} is not in 1..={MAX_JOBS}"),
        });
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.unwrap_or(0))
        .stack_size(WORKER_STACK)
        .build()
        .map_err(|e| StudyError::Threads(e.to_string()))
}

/// Runs `run` for every spec on `pool`, in parallel, and hands each finished run to `finish`
/// as it finishes (with its position in `specs`, its result and its wall time \[s\]); returns
/// what `finish` made, in the order of `specs`. Once `stop` is set no further run starts; runs
/// that end as interrupted are left out. An error or a panic of `run` is the run's
/// [`RunResult::Error`] with the message. `progress` hears of every run that ends.
pub fn run_all<T, F, G>(
    pool: &rayon::ThreadPool,
    specs: &[RunSpec],
    stop: &AtomicBool,
    progress: &dyn Progress,
    run: F,
    finish: G,
) -> Vec<T>
where
    T: Send,
    F: Fn(&RunSpec, &AtomicBool) -> Result<WalkResult, SimError> + Sync,
    G: Fn(usize, RunResult, f64) -> T + Sync,
{
    let done: Vec<Option<T>> = pool.install(|| {
        specs
            .par_iter()
            .enumerate()
            .map(|(position, spec)| {
                if stop.load(Ordering::Relaxed) {
                    return None;
                }
                let wall = Instant::now();
                let result = match catch_unwind(AssertUnwindSafe(|| run(spec, stop))) {
                    Ok(Ok(r)) => RunResult::of(Ok(&r)),
                    Ok(Err(e)) => RunResult::of(Err(e.to_string())),
                    Err(panic) => RunResult::of(Err(panic_message(panic.as_ref()))),
                };
                progress.run_ended(spec, result.as_ref());
                result.map(|r| finish(position, r, wall.elapsed().as_secs_f64()))
            })
            .collect()
    });
    done.into_iter().flatten().collect()
}

fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    let text = panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into());
    format!("panicked: {text}")
}

#[cfg(test)]
mod tests {
    use std::sync::Mutex;

    use super::*;
    use crate::config::Variant;
    use crate::run::outcome::{FallReason, Outcome};
    use crate::study::plan::Plan;

    fn result(outcome: Outcome) -> WalkResult {
        WalkResult {
            outcome,
            steps_completed: 2,
            steps_planned: 2,
            commands_clamped: None,
            sim_time: 3.0,
            time_shift: -0.25,
            resets: 4,
            tau_adjust_failures: 0,
            tracking: Default::default(),
            ik_clamps: 0,
            physics_steps: 3000,
            wall_time_s: 0.1,
            disturbance: Default::default(),
        }
    }

    /// A fake walk: seed 1 errors, seed 2 panics, seed 3 falls, seed 4 is interrupted, the
    /// others walk; seed 0 takes longest so that it finishes last.
    fn fake(spec: &RunSpec, _: &AtomicBool) -> Result<WalkResult, SimError> {
        match spec.seed {
            0 => {
                std::thread::sleep(std::time::Duration::from_millis(50));
                Ok(result(Outcome::Walked))
            }
            1 => Err(SimError::Threads("boom".into())),
            2 => panic!("fake panic"),
            3 => Ok(result(Outcome::Fell {
                time: 1.5,
                reason: FallReason::BodyTilted,
            })),
            4 => Ok(result(Outcome::Interrupted)),
            _ => Ok(result(Outcome::Walked)),
        }
    }

    /// Counts the runs that ended, and those stopped.
    #[derive(Default)]
    struct Count(Mutex<(usize, usize)>);

    impl Progress for Count {
        fn run_ended(&self, _: &RunSpec, result: Option<&RunResult>) {
            let mut c = self.0.lock().unwrap();
            c.0 += 1;
            c.1 += usize::from(result.is_none());
        }
    }

    #[test]
    fn run_all_keeps_the_order_and_records_errors_and_panics() {
        let plan = Plan::new(vec![0.0], 1, 0..6, vec![Variant::Tau]).unwrap();
        let specs: Vec<RunSpec> = (0..plan.len()).map(|i| plan.spec(i)).collect();
        let finished = Mutex::new(Vec::new());
        let count = Count::default();
        let results = run_all(
            &pool(Some(3)).unwrap(),
            &specs,
            &AtomicBool::new(false),
            &count,
            fake,
            |position, r, _| {
                finished.lock().unwrap().push(position);
                (position, r)
            },
        );
        // Every run but the interrupted one, in list order.
        let positions: Vec<usize> = results.iter().map(|(p, _)| *p).collect();
        assert_eq!(positions, [0, 1, 2, 3, 5]);
        let mut finished = finished.into_inner().unwrap();
        assert_ne!(finished, positions, "seed 0 finishes last");
        finished.sort_unstable();
        assert_eq!(finished, positions);
        assert_eq!(*count.0.lock().unwrap(), (6, 1));
        assert_eq!(
            results[1].1,
            RunResult::Error("cannot start the worker threads: boom".into())
        );
        assert_eq!(
            results[2].1,
            RunResult::Error("panicked: fake panic".into())
        );
        assert!(matches!(results[3].1, RunResult::Fell { time, .. } if time == 1.5));
        assert_eq!(results[0].1.outcome(), "walked");
    }

    #[test]
    fn a_set_stop_flag_starts_nothing_and_jobs_are_bounded() {
        let plan = Plan::new(vec![0.0], 1, 0..3, vec![Variant::Tau]).unwrap();
        let specs: Vec<RunSpec> = (0..plan.len()).map(|i| plan.spec(i)).collect();
        let results = run_all(
            &pool(Some(2)).unwrap(),
            &specs,
            &AtomicBool::new(true),
            &NoProgress,
            fake,
            |p, _, _| p,
        );
        assert!(results.is_empty());
        for jobs in [0, MAX_JOBS + 1] {
            assert!(matches!(
                pool(Some(jobs)),
                Err(StudyError::Invalid { field: "jobs", .. })
            ));
        }
    }
}
