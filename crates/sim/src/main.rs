//! `sim`: the command-line front end. See `sim --help` and the README.
//!
//! Every error reaches here as one [`SimError`], composed of the layers' own errors; this file
//! alone maps it to the exit status ([`exit_status`]): 2 for bad input (flags, input files, a
//! configuration out of range wherever it is found, the robot model, output paths), 3 for a
//! run that could not complete, 128 + N when signal N stopped the command.

#![forbid(unsafe_code)]

use std::process::ExitCode;

use clap::Parser;
use sim::cmd::cli::{Cli, Command};
use sim::config::ConfigError;
use sim::control::ControlError;
use sim::log::LogError;
use sim::world::error::WorldError;
use sim::SimError;

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // Help and version are not errors; everything else clap rejects is bad input,
            // reported on one line like every other error.
            if !e.use_stderr() {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            eprintln!("{}", one_line(&e.render().to_string()));
            return ExitCode::from(2);
        }
    };
    let result = match &cli.command {
        Some(Command::Pattern(args)) => sim::cmd::pattern::run(args).map(|()| ExitCode::SUCCESS),
        Some(Command::Sweep(args)) => sim::cmd::sweep::run(args),
        Some(Command::Figures(args)) => sim::cmd::figures::run(args).map(|()| ExitCode::SUCCESS),
        Some(Command::Config(args)) => sim::cmd::config::run(args),
        Some(Command::Push(args)) => sim::cmd::push::run(args),
        None => sim::cmd::walk::run(&cli.walk),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            // Every cause is one line already; should one not be, its lines are joined.
            eprintln!("error: {}", one_line(&e.to_string()));
            ExitCode::from(exit_status(&e))
        }
    }
}

/// Exit status of a bad input.
const BAD_INPUT: u8 = 2;
/// Exit status of a run that could not complete.
const RUN_FAILED: u8 = 3;

/// The exit status of an error: [`BAD_INPUT`] for bad input (flags, files, a configuration out
/// of its range, the model, output paths), [`RUN_FAILED`] for a run that could not complete,
/// 128 + the signal number for a command a signal stopped. Every variant is named, so that a
/// new one needs its status chosen here.
fn exit_status(e: &SimError) -> u8 {
    match e {
        SimError::Flag { .. }
        | SimError::InputFile { .. }
        | SimError::Io { .. }
        | SimError::ScenarioRun { .. }
        | SimError::Zmp(_)
        | SimError::Model(_)
        | SimError::Terrain(_) => BAD_INPUT,
        SimError::Config(e) => config_status(e),
        SimError::World(e) => world_status(e),
        SimError::Control(e) => control_status(e),
        SimError::Log(e) => log_status(e),
        SimError::Diverged { .. }
        | SimError::Observer(_)
        | SimError::Encode { .. }
        | SimError::Plot { .. }
        | SimError::Threads(_) => RUN_FAILED,
        SimError::Interrupted { status } => *status,
    }
}

/// A configuration out of its range is bad input wherever it is found (a file, `--set`, a
/// caller's value, a period that does not fit the model); the built-in one, or one that
/// cannot be encoded, is a run that could not complete.
fn config_status(e: &ConfigError) -> u8 {
    match e {
        ConfigError::Input(_)
        | ConfigError::Override { .. }
        | ConfigError::Implied { .. }
        | ConfigError::Invalid { .. }
        | ConfigError::ControlPeriod { .. } => BAD_INPUT,
        ConfigError::BuiltIn { .. } | ConfigError::Encode { .. } => RUN_FAILED,
    }
}

/// A robot model that cannot be read or used is bad input; a bad address MuJoCo gave for one
/// of its objects is not.
fn world_status(e: &WorldError) -> u8 {
    match e {
        WorldError::Input(_)
        | WorldError::Model(_)
        | WorldError::TerrainMarker { .. }
        | WorldError::RobotModel(_)
        | WorldError::ModelOption { .. } => BAD_INPUT,
        WorldError::ModelAddress(_) => RUN_FAILED,
    }
}

/// The controller's parameters (the pattern generator's, the model's) are bad input; a cycle
/// that cannot complete is not.
fn control_status(e: &ControlError) -> u8 {
    match e {
        ControlError::Config(e) => config_status(e),
        ControlError::World(e) => world_status(e),
        ControlError::Zmp(_) => BAD_INPUT,
        ControlError::Ik(_) | ControlError::NonFinite { .. } => RUN_FAILED,
    }
}

/// A log file that cannot be created and a live view that cannot listen (or whose `--rate` is
/// out of range) are bad input; a record or a write the log refuses is not.
fn log_status(e: &LogError) -> u8 {
    match e {
        LogError::Io { .. } | LogError::LiveView { .. } | LogError::Rate { .. } => BAD_INPUT,
        LogError::Config(e) => config_status(e),
        LogError::World(e) => world_status(e),
        LogError::Mcap { .. } | LogError::Record(_) | LogError::Encode { .. } => RUN_FAILED,
    }
}

/// A clap error message on one line: the usage and "for more information" paragraphs are
/// dropped (`--help` has them), and the remaining lines are joined (after a line ending in `:`
/// with a space, otherwise with `; `).
fn one_line(message: &str) -> String {
    let mut line = String::new();
    for part in message.lines().map(str::trim) {
        if part.starts_with("Usage:") || part.starts_with("For more information") {
            break;
        }
        if part.is_empty() {
            continue;
        }
        if !line.is_empty() {
            line.push_str(if line.ends_with(':') { " " } else { "; " });
        }
        line.push_str(part);
    }
    line
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use sim::run::walk::ObserverError;
    use sim::study::StudyError;
    use sim::world::kinematics::IkError;
    use sim::world::scene::{load_scene, RobotModel};
    use sim::world::terrain::Terrain;

    use super::*;

    fn io() -> std::io::Error {
        std::io::Error::new(std::io::ErrorKind::PermissionDenied, "denied")
    }

    /// A walk configuration handed to `prepare` by its caller (which reports it as
    /// `ConfigError::Invalid`: the test of `run::walk`), and a study's base configuration, out
    /// of their ranges are bad input, not the built-in configuration.
    #[test]
    fn a_callers_invalid_configuration_is_bad_input() {
        let e = SimError::from(ConfigError::Invalid {
            key: "plan.steps".into(),
            reason: "must be in [1, 1000], got 0".into(),
        });
        assert_eq!(exit_status(&e), BAD_INPUT, "{e}");
        let study = SimError::from(StudyError::Invalid {
            field: "base_config",
            reason: "plan.steps: must be in [1, 1000], got 0".into(),
        });
        assert_eq!(exit_status(&study), BAD_INPUT, "{study}");
    }

    /// A robot model that cannot be read, compiled or used, and a terrain out of its range,
    /// are bad input, whichever layer met them.
    #[test]
    fn model_and_terrain_errors_are_bad_input() {
        let missing = RobotModel::File("/nonexistent/hrp2c.xml".into());
        let e = SimError::from(load_scene(&missing, &Terrain::flat()).unwrap_err());
        assert_eq!(exit_status(&e), BAD_INPUT, "{e}");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("broken.xml");
        std::fs::write(&path, "<mujoco><worldbody><!-- TERRAIN --><body>").unwrap();
        let model = RobotModel::File(path.clone());
        let e = SimError::from(load_scene(&model, &Terrain::flat()).unwrap_err());
        assert_eq!(exit_status(&e), BAD_INPUT, "{e}");
        std::fs::write(&path, "<mujoco><worldbody/></mujoco>").unwrap();
        let e = SimError::from(load_scene(&model, &Terrain::flat()).unwrap_err());
        assert!(matches!(e, SimError::World(_)), "{e}");
        assert_eq!(exit_status(&e), BAD_INPUT, "{e}");
        let e = SimError::from(Terrain::random(0, -0.01, 0.25, 5).unwrap_err());
        assert_eq!(exit_status(&e), BAD_INPUT, "{e}");
    }

    /// Each layer's error keeps the status it had as a variant of the one crate-wide error.
    #[test]
    fn layer_errors_keep_their_statuses() {
        let path = PathBuf::from("x.mcap");
        let cases: Vec<(SimError, u8)> = vec![
            (SimError::flag("--push", ""), BAD_INPUT),
            // A model that names a joint the robot lacks (tests/model.rs).
            (
                SimError::from(mujoco::MjError::UnknownName {
                    kind: "joint",
                    name: "RLEG_JOINT6".into(),
                }),
                BAD_INPUT,
            ),
            (
                ConfigError::Override {
                    key: "plan.steps=0".into(),
                    reason: String::new(),
                }
                .into(),
                BAD_INPUT,
            ),
            (
                ConfigError::Implied {
                    key: "push.step".into(),
                    reason: String::new(),
                }
                .into(),
                BAD_INPUT,
            ),
            (
                ConfigError::ControlPeriod {
                    dt: 0.005,
                    timestep: 0.003,
                }
                .into(),
                BAD_INPUT,
            ),
            (
                ConfigError::BuiltIn {
                    key: "plan.steps".into(),
                    reason: String::new(),
                }
                .into(),
                RUN_FAILED,
            ),
            (
                ControlError::NonFinite {
                    signal: "auxiliary ZMP",
                    tau: 1.0,
                }
                .into(),
                RUN_FAILED,
            ),
            (ControlError::Ik(IkError::NonFinite).into(), RUN_FAILED),
            (
                ControlError::World(WorldError::ModelAddress(-1)).into(),
                RUN_FAILED,
            ),
            (
                ControlError::World(WorldError::RobotModel(String::new())).into(),
                BAD_INPUT,
            ),
            (
                LogError::Rate {
                    rate: 0.0,
                    max: 100.0,
                }
                .into(),
                BAD_INPUT,
            ),
            (
                LogError::Io {
                    path: path.clone(),
                    source: io(),
                }
                .into(),
                BAD_INPUT,
            ),
            (
                LogError::Mcap {
                    path: path.clone(),
                    reason: String::new(),
                }
                .into(),
                RUN_FAILED,
            ),
            (LogError::Record(String::new()).into(), RUN_FAILED),
            (SimError::Diverged { time: 1.0 }, RUN_FAILED),
            (SimError::Interrupted { status: 143 }, 143),
        ];
        for (e, status) in &cases {
            assert_eq!(exit_status(e), *status, "{e:?}");
        }
    }

    /// The run log's error out of a walk's observer is the log's again, with its status and
    /// message.
    #[test]
    fn an_observers_log_error_keeps_its_status() {
        let log = LogError::Io {
            path: "x.mcap".into(),
            source: io(),
        };
        let message = log.to_string();
        let e = SimError::from(ObserverError::from(log));
        assert!(matches!(e, SimError::Log(LogError::Io { .. })), "{e:?}");
        assert_eq!(exit_status(&e), BAD_INPUT);
        assert_eq!(e.to_string(), message);
        let e = SimError::from(ObserverError::from(SimError::Diverged { time: 0.5 }));
        assert!(matches!(e, SimError::Diverged { .. }), "{e:?}");
    }
}
