//! `sim`: the command-line front end. See `sim --help` and the README.

#![forbid(unsafe_code)]

use std::process::ExitCode;

use clap::Parser;
use sim::cmd::cli::{Cli, Command};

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
            ExitCode::from(e.exit_status())
        }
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
