//! `sim pattern SCENARIO.toml --out DIR`: one axis of the pattern generator run offline (no
//! physics), see [`crate::offline::pattern`].
//!
//! The scenario is parsed and validated and `DIR` checked (a writable directory, or one that
//! can be created), then the whole run is computed and the three outputs are rendered in
//! memory, before anything touches `DIR`; on any error `DIR` is neither created nor written.
//! Then `DIR` is created if needed and receives `series.csv`, `summary.json` and `plot.png`,
//! each written to a temporary file and renamed once all three are written
//! ([`fsutil::write_files`]), so no half-written file is ever left under these names.
//!
//! SIGINT, SIGTERM and SIGHUP end the command within [`signals::POLL`], in any phase (a long
//! offline run included), with exit status 128 + N; `DIR` is then not written, or, when the
//! signal came while the three files were being renamed into place, holds all three
//! ([`signals::run_interruptible`]).

use crate::cmd::cli::PatternArgs;
use crate::cmd::signals::{self, Work};
use crate::fsutil;
use crate::offline::pattern::{figure, run_scenario, series_csv, Summary};
use crate::offline::scenario;
use crate::plot;
use crate::SimError;

/// The files written into `--out`.
const FILES: [&str; 3] = ["series.csv", "summary.json", "plot.png"];

/// Runs the command: validate and run everything, then write the three files; a signal stops
/// it (see the module doc).
pub fn run(args: &PatternArgs) -> Result<(), SimError> {
    let args = args.clone();
    signals::run_interruptible(move |work| run_to_files(&args, work))
}

/// The work of [`run`], its files written through `work`.
fn run_to_files(args: &PatternArgs, work: &Work) -> Result<(), SimError> {
    let scenario = scenario::load(&args.scenario)?;
    fsutil::check_dir("--out", &args.out)?;
    let outputs = FILES.map(|name| args.out.join(name));
    let mut paths = vec![("SCENARIO", args.scenario.as_path())];
    paths.extend(outputs.iter().map(|p| ("--out", p.as_path())));
    fsutil::check_distinct(&paths)?;
    let run = run_scenario(&scenario)?;
    let summary = Summary::new(&scenario, &run);
    let csv = series_csv(&run);
    let json = serde_json::to_string_pretty(&summary).map_err(|e| SimError::Encode {
        what: "summary.json",
        reason: e.to_string(),
    })?;
    let png = plot::render_png(&figure(&scenario, &run)).map_err(|e| SimError::Plot {
        what: "plot.png".into(),
        reason: e.to_string(),
    })?;

    let out = &args.out;
    let json = format!("{json}\n");
    let [csv_name, json_name, png_name] = FILES;
    work.commit(|| {
        fsutil::write_files(
            out,
            &[
                (csv_name, csv.as_bytes()),
                (json_name, json.as_bytes()),
                (png_name, &png),
            ],
        )
    })?;
    println!(
        "{}: {} samples, finish {} (planned {:.3} s), max ZMP error after aux {:.3e} m; wrote {}",
        scenario.path.display(),
        summary.samples,
        summary
            .run
            .finish_time
            .map_or("never".to_owned(), |t| format!("{t:.3} s")),
        summary.run.planned_finish_time,
        summary.run.max_zmp_error_after,
        out.display()
    );
    Ok(())
}
