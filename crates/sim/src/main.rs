//! `sim`: the command-line front end. See `sim --help` and the README.

use std::process::ExitCode;

use clap::Parser;
use sim::cmd::cli::{Cli, Command};

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // Help and version are not errors; everything else clap rejects is bad input.
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let result = match &cli.command {
        Some(Command::Pattern(args)) => sim::cmd::pattern::run(args).map(|()| ExitCode::SUCCESS),
        Some(Command::Sweep(args)) => sim::cmd::sweep::run(args),
        Some(Command::Figures(args)) => sim::cmd::figures::run(args).map(|()| ExitCode::SUCCESS),
        Some(Command::Config(args)) => sim::cmd::config::run(args),
        None => sim::cmd::walk::run(&cli.walk),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_status())
        }
    }
}
