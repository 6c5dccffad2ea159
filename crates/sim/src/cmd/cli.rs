//! Command-line arguments (clap). The default command is a closed-loop walk; subcommands run
//! offline tools. This module only defines arguments; the commands read them.

use std::net::SocketAddr;
use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

use crate::config::Variant;
use crate::study::pairing::Metric;

/// Default seed of the plates of the closed-loop figures (Figs. 15-18).
pub const FIGURES_SEED: u64 = 0;

/// Biped walking with auxiliary ZMP control (Kajita et al., IROS 2006) on a simulated
/// HRP-2-class humanoid.
///
/// Exit status: 0 success (the robot walked), 1 the robot fell, 2 bad input (arguments, files,
/// model), 3 a run that could not complete, 128 + N stopped by signal N (130 Ctrl-C, 143
/// SIGTERM, 129 SIGHUP; the summary and run log are still written).
#[derive(Debug, Parser)]
#[command(name = "sim", version, args_conflicts_with_subcommands = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub walk: WalkArgs,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run one axis of the pattern generator offline (no physics) from a scenario file.
    Pattern(PatternArgs),
    /// Run many walks in parallel (amplitudes x seeds x variants x configurations) and
    /// tabulate success rates.
    Sweep(SweepArgs),
    /// Regenerate the paper's Figs. 5, 7, 9a, 9b, 10, 12, 13 and 15-18 as PNGs.
    Figures(FiguresArgs),
    /// Print the effective walk configuration (file, overrides and variant applied) as TOML.
    Config(ConfigArgs),
    /// Push-recovery study: the largest push survived per variant x Section II.A x direction
    /// x gait phase, by bisection; push.csv and a map per variant.
    Push(PushArgs),
}

/// The walk configuration: a file, overrides and the model, shared by every walking command.
#[derive(Debug, Args, Clone, Default)]
pub struct ConfigFlags {
    /// Walk configuration file (TOML; see configs/walk/default.toml). Default: the built-in
    /// configuration, identical to configs/walk/default.toml.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override one key of the configuration, e.g. `--set feedback.x.k3=0.1`; repeatable.
    #[arg(
        long = "set",
        value_name = "SECTION.KEY=VALUE",
        allow_hyphen_values = true
    )]
    pub set: Vec<String>,
    /// Robot model file (MJCF with the terrain marker). Default: the built-in
    /// models/hrp2c/hrp2c.xml. Its `<option>` must have a gravity of magnitude at most 100 m/s^2,
    /// a timestep in [1e-5, 0.01] s that divides preview.dt, and solver iterations in [1, 1000].
    #[arg(long, value_name = "PATH")]
    pub model: Option<PathBuf>,
}

/// External force on a single walk (see `crate::cmd::disturbance_flags`).
#[derive(Debug, Args, Clone, Default)]
pub struct ForceFlags {
    /// Push the robot once: DIRECTION (forward, backward, left, right, inward, outward), SIZE
    /// as a change of CoM velocity in m/s (0.3), an impulse (17Ns) or a force (170N), WHEN as
    /// stepK:F (fraction F of step K's single support), stepK:ds (middle of the double support
    /// ending step K) or Ts (T s after the controller starts); e.g.
    /// `--push forward:0.3@step3:0.5`. Sets the `[push]` section after --config and --set
    /// (duration and point from there, default 0.1 s at the waist).
    #[arg(long, value_name = "DIRECTION:SIZE[@WHEN]")]
    pub push: Option<String>,
    /// A constant external force FX,FY in newtons (world axes, x forward), e.g.
    /// `--external-force 50,0`; sets the `[external_force]` section (start, default the
    /// controller's start; duration, default the whole run; point, default the waist: from
    /// --config or --set).
    #[arg(long, value_name = "FX,FY", allow_hyphen_values = true)]
    pub external_force: Option<String>,
    /// Section II.A on: the known force (a force sensor at the point of contact) or the force
    /// estimated from the robot's own sensors enters paux = -f z_h / (M g).
    #[arg(long, value_enum, value_name = "MODE")]
    pub compensate: Option<crate::config::CompensationMode>,
}

/// The variant flags of a single walk.
#[derive(Debug, Args, Clone, Copy, Default)]
pub struct VariantFlags {
    /// The paper's Fig. 18 baseline: the resets of `[tau_adjust]` without eq. (28) (virtual
    /// time is not shifted, the internal signal u jumps at each reset).
    #[arg(long, conflicts_with_all = ["no_tau_adjust", "no_feedback"])]
    pub no_time_shift: bool,
    /// Keep everything but the resets and eq. (28): never reset, so the inverse system runs
    /// stabilised (eq. 23, the poles of `[inverse]`; a plain one diverges without resets).
    #[arg(long, conflicts_with = "no_feedback")]
    pub no_tau_adjust: bool,
    /// Switch the eq. (29) feedback off (open-loop pattern).
    #[arg(long)]
    pub no_feedback: bool,
}

#[derive(Debug, Args, Clone)]
pub struct PatternArgs {
    /// Scenario TOML file (see scenarios/paper/).
    pub scenario: PathBuf,
    /// Output directory for series.csv, summary.json and plot.png.
    #[arg(long)]
    pub out: PathBuf,
}

/// `sim sweep`: the definition of a sweep and where its files go, or `sim sweep merge`.
///
/// Exit status: 0 every run finished without error, 2 bad input (before any run), 3 some runs
/// errored (their message is in runs.csv), 128 + N stopped by signal N (the files hold the runs
/// that finished and say that they are partial).
#[derive(Debug, Args)]
#[command(
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true,
    after_help = "Exit status: 0 every run finished without error, 2 bad input (nothing run), 3 \
                  some runs errored (runs.csv has their messages), 128 + N stopped by signal N \
                  (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP; the files hold the finished runs and \
                  start with a '# partial' line)."
)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub command: Option<SweepCommand>,
    /// Plate height amplitudes in metres, comma-separated (e.g. 0,0.01,0.03). Amplitude 0 is
    /// random plates that are all at height 0.
    #[arg(long, allow_hyphen_values = true, required = true)]
    pub amplitudes: Option<String>,
    /// Terrain seeds as a half-open range A..B (e.g. 0..100 is seeds 0 to 99).
    #[arg(long, allow_hyphen_values = true, required = true)]
    pub seeds: Option<String>,
    /// Variants, comma-separated, from tau, no-time-shift (the paper's Fig. 18 baseline:
    /// resets without eq. 28), no-tau, open-loop.
    #[arg(long, default_value = "tau,no-tau,open-loop")]
    pub variants: String,
    /// Worker threads, 1 to 256 (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Number of steps of each walk (default: `[plan].steps` of the configuration).
    #[arg(long)]
    pub steps: Option<usize>,
    /// Walk configuration file (see `sim --help`).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Sweep one key over values, e.g. `--set feedback.x.k3=0,0.05,0.1` (a single value just
    /// overrides it); several --set make a grid.
    #[arg(
        long = "set",
        value_name = "SECTION.KEY=V1,V2,...",
        allow_hyphen_values = true
    )]
    pub set: Vec<String>,
    /// Robot model file (see `sim --help`).
    #[arg(long, value_name = "PATH")]
    pub model: Option<PathBuf>,
    /// Run only shard K of N (0-based): the runs whose index in the run list is K modulo N.
    /// `auto` reads K and N from SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT (a Slurm job
    /// array), or K from JOB_COMPLETION_INDEX (a Kubernetes Indexed Job) and N from
    /// --shard-count.
    #[arg(long, value_name = "K/N|auto")]
    pub shard: Option<String>,
    /// N of `--shard auto`: the number of shards (required with JOB_COMPLETION_INDEX; with
    /// Slurm it replaces SLURM_ARRAY_TASK_COUNT).
    #[arg(long, value_name = "N", requires = "shard")]
    pub shard_count: Option<usize>,
    /// Skip the runs already in DIR (runs.csv, or runs.partial.csv of an interrupted sweep)
    /// and add the others; DIR must hold the same sweep written by the same build of sim
    /// (sweep.json).
    #[arg(long)]
    pub resume: bool,
    /// Output directory: runs.csv, nodes.csv, sweep.json, and without --shard success.csv
    /// and success.png.
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
}

/// The subcommands of `sim sweep`.
#[derive(Debug, Subcommand)]
pub enum SweepCommand {
    /// Join the output directories of the shards of one sweep (`sim sweep --shard K/N`) into
    /// the files a single-machine `sim sweep` of the same definition writes, byte for byte.
    Merge(MergeArgs),
    /// Compare two variants of a finished sweep seed by seed: per amplitude and configuration,
    /// the median of the per-seed differences of a metric over the seeds both walked, how many
    /// are lower and higher, and the two-sided sign test.
    Pair(PairArgs),
}

/// `sim sweep pair`.
#[derive(Debug, Args)]
pub struct PairArgs {
    /// The sweep's output directory (sweep.json and runs.csv).
    #[arg(value_name = "DIR")]
    pub dir: PathBuf,
    /// The variant compared.
    #[arg(long, value_enum, default_value = "tau")]
    pub variant: Variant,
    /// The variant it is compared with.
    #[arg(long, value_enum)]
    pub baseline: Variant,
    /// The column of runs.csv compared.
    #[arg(long, value_enum)]
    pub metric: Metric,
}

/// `sim sweep merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The output directories of the shards.
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Output directory for the merged runs.csv, nodes.csv, sweep.json, success.csv and
    /// success.png (not one of the shard directories).
    #[arg(long)]
    pub out: PathBuf,
    /// Merge even when runs of the sweep are missing (the files then say they are partial).
    #[arg(long)]
    pub allow_partial: bool,
    /// Merge directories written by different builds of sim (`version` in sweep.json); the
    /// merged sweep.json lists every version.
    #[arg(long)]
    pub allow_mixed_versions: bool,
}

#[derive(Debug, Args, Clone)]
pub struct FiguresArgs {
    /// Output directory for the PNGs (fig05.png ... fig18.png, zmp_tracking.png,
    /// step_durations.png, fig16_force.png and step_durations_force.png).
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the random plates of the closed-loop walks (Figs. 15-18).
    #[arg(long, default_value_t = FIGURES_SEED, allow_negative_numbers = true)]
    pub seed: u64,
    /// Number of steps of the closed-loop walks, [1, 1000] (default: `[plan].steps`).
    #[arg(long, allow_negative_numbers = true)]
    pub steps: Option<usize>,
    /// Plate height amplitude of the closed-loop walks in metres, [0, 0.2] (default 0.03, the
    /// paper's ±30 mm; 0: flat ground).
    #[arg(long, allow_negative_numbers = true)]
    pub amplitude: Option<f64>,
    /// Directory of the paper's scenario files (default: the built-in copies of
    /// scenarios/paper).
    #[arg(long)]
    pub scenarios: Option<PathBuf>,
    #[command(flatten)]
    pub config: ConfigFlags,
}

#[derive(Debug, Args, Clone)]
pub struct ConfigArgs {
    #[command(flatten)]
    pub config: ConfigFlags,
    #[command(flatten)]
    pub forces: ForceFlags,
    #[command(flatten)]
    pub variant: VariantFlags,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TerrainKind {
    Flat,
    Random,
    /// Level plates, one of them (`--plate-index`) at `--plate-height`.
    Plate,
}

#[derive(Debug, Args)]
pub struct WalkArgs {
    /// Ground: flat, random plates of height uniform in [-amplitude, +amplitude], or level
    /// plates with one plate at another height (plate: a single touchdown error).
    #[arg(long, value_enum, default_value_t = TerrainKind::Flat)]
    pub terrain: TerrainKind,
    /// Seed of the plate heights (random terrain) [default: 0].
    #[arg(long, allow_negative_numbers = true)]
    pub seed: Option<u64>,
    /// Plate height amplitude in metres, [0, 0.2] (random terrain) [default: 0.03].
    #[arg(long, allow_hyphen_values = true)]
    pub amplitude: Option<f64>,
    /// The plate of `--terrain plate` that is not level: footstep N lands on plate N (plate 0
    /// carries the initial stance), [1, steps + 1] [default: 2].
    #[arg(long, allow_negative_numbers = true)]
    pub plate_index: Option<usize>,
    /// Height of that plate in metres, [-0.2, 0.2] (below 0: the foot lands late)
    /// [default: -0.04].
    #[arg(long, allow_hyphen_values = true)]
    pub plate_height: Option<f64>,
    /// Number of steps, the closing step included, [1, 1000] (default: `[plan].steps`).
    #[arg(long, allow_negative_numbers = true)]
    pub steps: Option<usize>,
    /// Walk this footstep plan (TOML, or JSON for a `.json` name; docs/footsteps.md) instead
    /// of the straight walk of `[plan]`; flat ground only. Checked before the walk: every
    /// step within reach of its stance foot, soles apart, yaw change and durations bounded.
    #[arg(long, value_name = "FILE", conflicts_with = "steps")]
    pub footsteps: Option<PathBuf>,
    /// Steer the walk by the timed velocity commands of this file (TOML, or JSON for a
    /// `.json` name; docs/footsteps.md#velocity-commands): its footsteps are planned online,
    /// at most --steps of them; the walk stops in place when the commands time out. Flat
    /// ground only.
    #[arg(long, value_name = "FILE", conflicts_with = "footsteps")]
    pub commands: Option<PathBuf>,
    /// Steer the walk from the live view: the velocity commands that viewers publish on
    /// `/cmd_vel` (Foxglove's Teleop panel of foxglove/layout.json) plan its footsteps online,
    /// as with --commands; the robot steps in place until the first command comes, and stops
    /// in place when none has come for `TELEOP_TIMEOUT` (0.5 s of walk time). Needs --live;
    /// flat ground only.
    #[arg(long, requires = "live", conflicts_with_all = ["footsteps", "commands"])]
    pub teleop: bool,
    #[command(flatten)]
    pub variant: VariantFlags,
    #[command(flatten)]
    pub config: ConfigFlags,
    #[command(flatten)]
    pub forces: ForceFlags,
    /// Write the run's summary as JSON to this file.
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// Write the run to an MCAP file for Foxglove. Without PATH:
    /// `runs/<terrain>-seed<N>-a<amplitude in mm>-<variant>.mcap` in the current directory
    /// (runs/ is created; flat ground has amplitude 0), `runs/plate-<index>-h<height in
    /// mm>-<variant>.mcap` for `--terrain plate`.
    #[arg(long, value_name = "PATH", num_args = 0..=1)]
    pub mcap: Option<Option<PathBuf>>,
    /// Serve the walk live to Foxglove (Open connection > Foxglove WebSocket) at IP:PORT
    /// (default 127.0.0.1:8765; port 0 picks a free port), with the topics of the MCAP log. The
    /// walk starts once a viewer subscribes and runs at --rate times real time. Works with
    /// --mcap.
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        default_missing_value = crate::log::live::DEFAULT_ADDR
    )]
    pub live: Option<SocketAddr>,
    /// Speed of the live view: simulated seconds per wall-clock second, in (0, 100].
    #[arg(
        long,
        default_value_t = 1.0,
        requires = "live",
        allow_negative_numbers = true
    )]
    pub rate: f64,
}

/// `sim push`: a push-recovery study (`crate::cmd::push`), or `sim push merge`.
#[derive(Debug, Args)]
#[command(
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true,
    after_help = "Exit status: 0 every cell finished, 2 bad input (nothing run), 3 a walk could \
                  not run, 128 + N stopped by signal N (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP; \
                  only push.json is written)."
)]
pub struct PushArgs {
    #[command(subcommand)]
    pub command: Option<PushCommand>,
    /// Variants, comma-separated, from tau, no-tau, open-loop.
    #[arg(long, default_value = "tau,no-tau,open-loop")]
    pub variants: String,
    /// Section II.A modes, comma-separated, from off, known, estimated.
    #[arg(long, default_value = "off,estimated")]
    pub compensation: String,
    /// Push directions, comma-separated, from forward, backward, left, right, inward, outward.
    #[arg(long, default_value = "forward,backward,inward,outward")]
    pub directions: String,
    /// Gait phases, comma-separated: ssP (P % of the pushed step's single support, 0 to 100)
    /// and ds (the middle of the double support that ends it).
    #[arg(long, default_value = "ss20,ss50,ss80,ds")]
    pub phases: String,
    /// The pushed step, [1, steps].
    #[arg(long, default_value_t = 4, allow_negative_numbers = true)]
    pub step: usize,
    /// The bisection's bracket LOW..HIGH of dv in m/s, 0 < LOW < HIGH <= 5, multiples of
    /// 0.001.
    #[arg(long, default_value = "0.05..1.55", allow_hyphen_values = true)]
    pub bracket: String,
    /// The bisection's resolution in m/s, a multiple of 0.001 that divides HIGH - LOW.
    #[arg(long, default_value = "0.01", allow_hyphen_values = true)]
    pub resolution: String,
    /// Walks per cell at evenly spaced dv below the result that check the monotonicity the
    /// bisection assumes, [0, 10].
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    pub checks: usize,
    /// Number of steps of each walk (default: `[plan].steps` of the configuration).
    #[arg(long, allow_negative_numbers = true)]
    pub steps: Option<usize>,
    #[command(flatten)]
    pub config: ConfigFlags,
    /// Worker threads, 1 to 256 (default: all cores).
    #[arg(long, allow_negative_numbers = true)]
    pub jobs: Option<usize>,
    /// Run only shard K of N (0-based): the cells whose index is K modulo N; `auto` as for
    /// `sim sweep --shard`.
    #[arg(long, value_name = "K/N|auto")]
    pub shard: Option<String>,
    /// N of `--shard auto` (see `sim sweep --shard-count`).
    #[arg(long, value_name = "N", requires = "shard")]
    pub shard_count: Option<usize>,
    /// Output directory: push.json, push.csv and, without --shard, push-VARIANT.png.
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
}

/// The subcommands of `sim push`.
#[derive(Debug, Subcommand)]
pub enum PushCommand {
    /// Join the output directories of the shards of one push study (`sim push --shard K/N`)
    /// into the files a single `sim push` of the same definition writes, byte for byte.
    Merge(PushMergeArgs),
}

/// `sim push merge`.
#[derive(Debug, Args)]
pub struct PushMergeArgs {
    /// The output directories of the shards.
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Output directory for the merged push.json, push.csv and maps (not one of the shards').
    #[arg(long)]
    pub out: PathBuf,
}
