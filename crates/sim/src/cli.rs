//! Command-line arguments (clap). The default command is a closed-loop walk; subcommands
//! run offline tools.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

/// Biped walking with auxiliary ZMP control (Kajita et al., IROS 2006) on a simulated
/// HRP-2-class humanoid.
///
/// Exit status: 0 success (the robot walked), 1 the robot fell, 2 bad input
/// (arguments, files, model), 3 a run that could not complete, 130 a walk stopped by Ctrl-C
/// (its summary and run log are still written).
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
    /// Run many walks in parallel (amplitudes x seeds x variants) and tabulate success rates.
    Sweep(SweepArgs),
    /// Regenerate the paper's Figs. 5, 7, 9a, 9b, 10, 12, 13 and 15-18 as PNGs.
    Figures(FiguresArgs),
}

#[derive(Debug, Args)]
pub struct PatternArgs {
    /// Scenario TOML file (see scenarios/paper/).
    pub scenario: PathBuf,
    /// Output directory for series.csv, summary.json and plot.png.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Plate height amplitudes in metres, comma-separated (e.g. 0,0.01,0.03). Amplitude 0 is
    /// random plates that are all at height 0.
    #[arg(long, allow_hyphen_values = true)]
    pub amplitudes: String,
    /// Terrain seeds as a half-open range A..B (e.g. 0..100 is seeds 0 to 99).
    #[arg(long, allow_hyphen_values = true)]
    pub seeds: String,
    /// Variants, comma-separated, from tau, no-tau, open-loop.
    #[arg(long, default_value = "tau,no-tau,open-loop")]
    pub variants: String,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Number of steps of each walk.
    #[arg(long, default_value_t = 10)]
    pub steps: usize,
    /// Output directory for runs.csv, success.csv and success.png.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
pub struct FiguresArgs {
    /// Output directory for the PNGs (fig05.png ... fig18.png).
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the random plates of the closed-loop walks (Figs. 15-18).
    #[arg(long, default_value_t = crate::figures::DEFAULT_SEED)]
    pub seed: u64,
    /// Number of steps of the closed-loop walks.
    #[arg(long, default_value_t = 10)]
    pub steps: usize,
    /// Directory of the paper's scenario files (default: the workspace's scenarios/paper).
    #[arg(long)]
    pub scenarios: Option<PathBuf>,
}

/// A controller addition beyond eq. (29) that `--disable` can switch off (the fields of
/// [`crate::controller::ControllerConfig`] of the same names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Addition {
    /// The multibody correction of the reference ZMP.
    MultibodyCorrection,
    /// The ankle compliance (foot damping control).
    Compliance,
    /// Touchdown handling.
    Touchdown,
    /// The velocity feed-forward to the position servos.
    ServoFeedforward,
    /// The first-order hold of the servo controls.
    ServoInterpolation,
}

impl Addition {
    /// Switches this addition off in `config`.
    pub fn disable(self, config: &mut crate::controller::ControllerConfig) {
        match self {
            Addition::MultibodyCorrection => config.multibody_correction = None,
            Addition::Compliance => config.compliance = None,
            Addition::Touchdown => config.touchdown = false,
            Addition::ServoFeedforward => config.servo_feedforward = false,
            Addition::ServoInterpolation => config.servo_interpolation = false,
        }
    }

    /// Switches this addition on in `config` (with its default settings).
    pub fn enable(self, config: &mut crate::controller::ControllerConfig) {
        let defaults = crate::controller::ControllerConfig::default();
        match self {
            Addition::MultibodyCorrection => {
                config.multibody_correction = Some(
                    defaults
                        .multibody_correction
                        .unwrap_or(crate::controller::MultibodyCorrection { iterations: 3 }),
                )
            }
            Addition::Compliance => {
                config.compliance = Some(defaults.compliance.unwrap_or_default())
            }
            Addition::Touchdown => config.touchdown = true,
            Addition::ServoFeedforward => config.servo_feedforward = true,
            Addition::ServoInterpolation => config.servo_interpolation = true,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TerrainKind {
    Flat,
    Random,
}

#[derive(Debug, Args)]
pub struct WalkArgs {
    /// Ground: flat, or random plates of height uniform in [-amplitude, +amplitude].
    #[arg(long, value_enum, default_value_t = TerrainKind::Flat)]
    pub terrain: TerrainKind,
    /// Seed of the plate heights (random terrain).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Plate height amplitude in metres (random terrain).
    #[arg(long, default_value_t = 0.03, allow_negative_numbers = true)]
    pub amplitude: f64,
    /// Number of steps (swing phases, the closing step included).
    #[arg(long, default_value_t = 10)]
    pub steps: usize,
    /// Keep everything but eq. (28): stabilised inverse system only, no reset.
    #[arg(long)]
    pub no_tau_adjust: bool,
    /// Switch the eq. (29) feedback off (open-loop pattern).
    #[arg(long)]
    pub no_feedback: bool,
    /// Switch off controller additions beyond the paper's method (for measurements; every
    /// variant has them on by default), comma-separated.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub disable: Vec<Addition>,
    /// Switch on controller additions that are off by default, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub enable: Vec<Addition>,
    /// Write the run's summary as JSON to this file.
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// Write the run to an MCAP file for Foxglove. Without PATH:
    /// runs/<terrain>-seed<N>-a<amplitude in mm>-<variant>.mcap in the current directory
    /// (runs/ is created; flat ground has amplitude 0).
    #[arg(long, value_name = "PATH", num_args = 0..=1)]
    pub mcap: Option<Option<PathBuf>>,
}
