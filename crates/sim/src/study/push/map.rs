//! The map of a variant, `push-<variant>.png`: one panel per Section II.A mode, each a grid of
//! push direction (rows) x gait phase (columns), the cell coloured by the largest `dv`
//! survived (red at 0, yellow at half the bracket's high end, green at it) with the value
//! written in it (`>=H` when the high end `H` walked, `<L` when the low end `L` fell, `!` after
//! the value when a monotonicity check fell below it).

use image::{codecs::png::PngEncoder, ColorType, ImageEncoder};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::table::PushRow;
use super::{mms_text, PushStudy};
use crate::config::Variant;

/// Size of one panel in pixels.
const PANEL: (u32, u32) = (380, 420);
/// Width of the direction labels left of the first panel \[px\].
const LABELS: u32 = 90;
/// Smallest width of a map \[px\] (the title's).
const MIN_WIDTH: u32 = 720;

/// The file name of the map of `variant`.
pub fn map_name(variant: Variant) -> String {
    format!("push-{}.png", variant.name())
}

/// Why the map of a variant was not drawn.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{file} not written: {reason}")]
pub struct MapSkipped {
    pub file: String,
    pub reason: String,
}

/// The colour of `dv` on the scale `[0, high]`.
fn colour(dv: f64, high: f64) -> RGBColor {
    let stops = [
        (215.0, 48.0, 39.0),
        (254.0, 224.0, 139.0),
        (26.0, 152.0, 80.0),
    ];
    let t = (dv / high).clamp(0.0, 1.0) * 2.0;
    let (a, b, f) = if t < 1.0 {
        (stops[0], stops[1], t)
    } else {
        (stops[1], stops[2], t - 1.0)
    };
    let mix = |x: f64, y: f64| (x + (y - x) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The text of a cell.
fn label(row: &PushRow, study: &PushStudy) -> String {
    let d = study.definition();
    let value = match (row.dv_survived, row.dv_failed) {
        (None, _) => format!("<{}", mms_text(d.low)),
        (Some(_), None) => format!(">={}", mms_text(d.high)),
        // As many decimals as the resolution has.
        (Some(v), Some(_)) if d.resolution.is_multiple_of(10) => format!("{v:.2}"),
        (Some(v), Some(_)) => format!("{v:.3}"),
    };
    if row.check_failed.is_some() {
        value + "!"
    } else {
        value
    }
}

/// The PNG of the map of `variant` from `rows`, the rows of every cell of the whole study in
/// cell order.
pub fn map_png(
    study: &PushStudy,
    variant: Variant,
    rows: &[PushRow],
) -> Result<Vec<u8>, MapSkipped> {
    let skipped = |reason: String| MapSkipped {
        file: map_name(variant),
        reason,
    };
    let d = study.definition();
    let panels = d.compensations.len() as u32;
    let (w, h) = ((LABELS + PANEL.0 * panels).max(MIN_WIDTH), PANEL.1);
    let mut pixels = vec![255u8; w as usize * h as usize * 3];
    let draw = |e: DrawingAreaErrorKind<_>| skipped(e.to_string());
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw)?;
        let push = &d.base.push;
        let title = format!(
            "{}: largest dv survived [m/s], {} s push at the {}, step {} (colour 0 to {})",
            variant.name(),
            push.duration,
            push.point.name(),
            d.step,
            mms_text(d.high)
        );
        let centre = Pos::new(HPos::Center, VPos::Center);
        let text = |size: f64| TextStyle::from(("sans-serif", size).into_font());
        root.draw(&Text::new(
            title,
            ((w / 2) as i32, 16),
            text(17.0).pos(centre),
        ))
        .map_err(draw)?;
        let (top, bottom) = (70i32, 40i32);
        let nr = d.directions.len() as i32;
        let nc = d.phases.len() as i32;
        let cell_w = (PANEL.0 as i32 - 10) / nc;
        let cell_h = (h as i32 - top - bottom) / nr;
        for (r, direction) in d.directions.iter().enumerate() {
            let y = top + r as i32 * cell_h + cell_h / 2;
            root.draw(&Text::new(
                direction.name(),
                (LABELS as i32 / 2, y),
                text(15.0).pos(centre),
            ))
            .map_err(draw)?;
        }
        for (p, &compensation) in d.compensations.iter().enumerate() {
            let x0 = LABELS as i32 + p as i32 * PANEL.0 as i32;
            root.draw(&Text::new(
                format!("Section II.A {}", compensation.name()),
                (x0 + PANEL.0 as i32 / 2, 48),
                text(16.0).pos(centre),
            ))
            .map_err(draw)?;
            for (c, phase) in d.phases.iter().enumerate() {
                root.draw(&Text::new(
                    phase.name(),
                    (x0 + c as i32 * cell_w + cell_w / 2, h as i32 - bottom / 2),
                    text(15.0).pos(centre),
                ))
                .map_err(draw)?;
            }
            for (i, row) in rows.iter().enumerate() {
                let cell = study.cell(i);
                if cell.variant != variant || cell.compensation != compensation {
                    continue;
                }
                let r = d.directions.iter().position(|x| *x == cell.direction);
                let c = d.phases.iter().position(|x| *x == cell.phase);
                let (Some(r), Some(c)) = (r, c) else {
                    continue;
                };
                let (x, y) = (x0 + c as i32 * cell_w, top + r as i32 * cell_h);
                let fill = colour(row.dv_survived.unwrap_or(0.0), f64::from(d.high) / 1000.0);
                root.draw(&Rectangle::new(
                    [(x + 1, y + 1), (x + cell_w - 1, y + cell_h - 1)],
                    fill.filled(),
                ))
                .map_err(draw)?;
                root.draw(&Text::new(
                    label(row, study),
                    (x + cell_w / 2, y + cell_h / 2),
                    text(18.0).pos(centre),
                ))
                .map_err(draw)?;
            }
        }
        root.present().map_err(draw)?;
    }
    let mut png = Vec::new();
    PngEncoder::new(&mut png)
        .write_image(&pixels, w, h, ColorType::Rgb8)
        .map_err(|e| skipped(e.to_string()))?;
    Ok(png)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scale_runs_from_red_through_yellow_to_green() {
        assert_eq!(colour(0.0, 1.5), RGBColor(215, 48, 39));
        assert_eq!(colour(0.75, 1.5), RGBColor(254, 224, 139));
        assert_eq!(colour(2.0, 1.5), RGBColor(26, 152, 80));
    }
}
