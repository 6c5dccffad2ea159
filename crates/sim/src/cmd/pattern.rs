//! `sim pattern SCENARIO.toml --out DIR`: one axis of the pattern generator run offline (no
//! physics), see [`crate::offline::pattern`].
//!
//! The scenario is parsed and validated and the whole run computed, and the three outputs are
//! rendered in memory, before anything touches `DIR`; on any error `DIR` is neither created nor
//! written. Then `DIR` is created if needed and receives `series.csv`, `summary.json` and
//! `plot.png`.

use std::path::Path;

use crate::cmd::cli::PatternArgs;
use crate::offline::pattern::{figure, run_scenario, series_csv, Summary};
use crate::offline::scenario;
use crate::plot;
use crate::SimError;

/// Runs the command: validate and run everything, then write the three files.
pub fn run(args: &PatternArgs) -> Result<(), SimError> {
    let scenario = scenario::load(&args.scenario)?;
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
    std::fs::create_dir_all(out).map_err(|source| SimError::Io {
        path: out.clone(),
        source,
    })?;
    write(&out.join("series.csv"), csv.as_bytes())?;
    write(&out.join("summary.json"), format!("{json}\n").as_bytes())?;
    write(&out.join("plot.png"), &png)?;
    println!(
        "{}: {} samples, finish {} (planned {:.3} s), max ZMP error after aux {:.3e} m; wrote {}",
        scenario.path.display(),
        summary.samples,
        summary
            .finish_time
            .map_or("never".to_owned(), |t| format!("{t:.3} s")),
        summary.planned_finish_time,
        summary.max_zmp_error_after,
        out.display()
    );
    Ok(())
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), SimError> {
    std::fs::write(path, bytes).map_err(|source| SimError::Io {
        path: path.to_owned(),
        source,
    })
}
