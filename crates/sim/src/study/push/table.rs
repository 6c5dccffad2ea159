//! `push.csv`: one row per cell of a push-recovery study, in cell order, written and read back.
//!
//! Columns: `variant`, `compensation` (Section II.A: `off`, `known`, `estimated`),
//! `direction`, `phase` (`ssP`: P % of the single support of the pushed step; `ds`: the middle
//! of the double support that ends it), `dv_survived` (the largest `dv` \[m/s\] survived, empty
//! when the bracket's low end falls), `dv_failed` (the smallest `dv` that fell, empty when the
//! bracket's high end walks), `walks` (the walks of the cell), `fail_outcome`, `fail_reason`
//! and `fail_time` (of the walk at `dv_failed`: `fell` with the fall reason, or `diverged`,
//! and the simulation time \[s\] to the millisecond), `check_failed` (the smallest `dv` below
//! `dv_survived` that fell in a monotonicity check, empty when every check walked).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::PushStudy;
use crate::fsutil;
use crate::study::error::StudyError;
use crate::SimError;

/// The columns of `push.csv`.
pub const COLUMNS: [&str; 11] = [
    "variant",
    "compensation",
    "direction",
    "phase",
    "dv_survived",
    "dv_failed",
    "walks",
    "fail_outcome",
    "fail_reason",
    "fail_time",
    "check_failed",
];

/// Largest `push.csv` read back \[bytes\].
pub const MAX_CSV_BYTES: u64 = 16 << 20;

/// One cell's result, a row of `push.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PushRow {
    pub variant: String,
    pub compensation: String,
    pub direction: String,
    pub phase: String,
    /// \[m/s\].
    pub dv_survived: Option<f64>,
    /// \[m/s\].
    pub dv_failed: Option<f64>,
    pub walks: usize,
    /// `fell` or `diverged`, empty without a failure.
    pub fail_outcome: String,
    /// The fall reason (`body-tilted`, ...), empty unless it fell.
    pub fail_reason: String,
    /// \[s\].
    pub fail_time: Option<f64>,
    /// \[m/s\].
    pub check_failed: Option<f64>,
}

impl PushRow {
    /// Whether this is a row of cell `i` of `study` (its four labels).
    pub fn is_cell(&self, study: &PushStudy, i: usize) -> bool {
        let c = study.cell(i);
        self.variant == c.variant.name()
            && self.compensation == c.compensation.name()
            && self.direction == c.direction.name()
            && self.phase == c.phase.name()
    }
}

fn encode(e: impl std::fmt::Display) -> StudyError {
    SimError::Encode {
        what: "push.csv",
        reason: e.to_string(),
    }
    .into()
}

/// The bytes of `push.csv` with `rows` in the order given.
pub fn push_csv(rows: &[PushRow]) -> Result<Vec<u8>, StudyError> {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    w.write_record(COLUMNS).map_err(encode)?;
    for row in rows {
        w.serialize(row).map_err(encode)?;
    }
    w.into_inner().map_err(encode)
}

/// The rows of the `push.csv` at `path`, each checked to be a cell of `study` in its shard:
/// `(cell index, row)` in file order. Errors: [`StudyError::File`] naming the line.
pub fn read_push_csv(path: &Path, study: &PushStudy) -> Result<Vec<(usize, PushRow)>, StudyError> {
    let bad = |location: String, reason: String| StudyError::file(path, &location, reason);
    let file = fsutil::open_regular(path)?;
    let size = file.metadata().map(|m| m.len()).unwrap_or(0);
    if size > MAX_CSV_BYTES {
        return Err(bad(
            "file".into(),
            format!("{size} bytes, more than {MAX_CSV_BYTES}"),
        ));
    }
    let mut reader = csv::ReaderBuilder::new().from_reader(file);
    let header = reader
        .headers()
        .map_err(|e| bad("line 1".into(), e.to_string()))?
        .clone();
    if header.iter().ne(COLUMNS) {
        return Err(bad(
            "line 1".into(),
            format!("the header is not {}", COLUMNS.join(",")),
        ));
    }
    let indices = study.indices();
    let mut rows = Vec::new();
    for (n, record) in reader.deserialize::<PushRow>().enumerate() {
        let line = format!("line {}", n + 2);
        let row = record.map_err(|e| bad(line.clone(), e.to_string()))?;
        let index = indices
            .iter()
            .copied()
            .find(|&i| row.is_cell(study, i))
            .ok_or_else(|| {
                bad(
                    line.clone(),
                    "not a cell of the study (or of the shard) in push.json".into(),
                )
            })?;
        rows.push((index, row));
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_has_the_documented_bytes() {
        let rows = [PushRow {
            variant: "tau".into(),
            compensation: "off".into(),
            direction: "forward".into(),
            phase: "ss50".into(),
            dv_survived: Some(0.7),
            dv_failed: Some(0.71),
            walks: 11,
            fail_outcome: "fell".into(),
            fail_reason: "body-tilted".into(),
            fail_time: Some(4.5),
            check_failed: None,
        }];
        let text = String::from_utf8(push_csv(&rows).unwrap()).unwrap();
        assert_eq!(
            text,
            "variant,compensation,direction,phase,dv_survived,dv_failed,walks,fail_outcome,\
             fail_reason,fail_time,check_failed\ntau,off,forward,ss50,0.7,0.71,11,fell,\
             body-tilted,4.5,\n"
        );
    }
}
