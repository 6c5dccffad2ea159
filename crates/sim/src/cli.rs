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
}

#[derive(Debug, Args)]
pub struct PatternArgs {
    /// Scenario TOML file (see scenarios/paper/).
    pub scenario: PathBuf,
    /// Output directory for series.csv, summary.json and plot.png.
    #[arg(long)]
    pub out: PathBuf,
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
    /// Write the run's summary as JSON to this file.
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// Write the run to an MCAP file for Foxglove. Without PATH:
    /// runs/<terrain>-seed<N>-a<amplitude in mm>-<variant>.mcap in the current directory
    /// (runs/ is created; flat ground has amplitude 0).
    #[arg(long, value_name = "PATH", num_args = 0..=1)]
    pub mcap: Option<Option<PathBuf>>,
}
