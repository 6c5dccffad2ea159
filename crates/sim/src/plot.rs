//! Figures as PNG: several panels stacked vertically over a shared x axis.
//!
//! Used by `sim pattern`, `sim figures` and `sim sweep`. A [`Figure`] is a title, an x-axis label
//! and a list of [`Panel`]s; each panel has a y-axis label and [`Series`] of `(x, y)` points with
//! a legend. A series is drawn as a [`Mark`]: a line (time series, or an x-y path such as a
//! ground projection), markers, both, or dotted vertical lines at its x values (events such as
//! support-phase changes); it may carry interval bars (confidence intervals).
//! [`render_png`] draws it with plotters' bitmap backend in memory and returns the encoded PNG, so
//! a caller can validate everything before it writes a file.
//!
//! The y range of a panel covers the series that have `sets_range` set (all of them if none
//! has). Other series are cut where they leave that range: a diverging signal (the CoM of the paper's
//! Fig. 7) then leaves the panel instead of flattening the signals that matter. Non-finite points
//! are skipped.

use image::{codecs::png::PngEncoder, ColorType, ImageEncoder};
use plotters::element::DashedPathElement;
use plotters::prelude::*;

/// Colours for series, in the order callers usually want them.
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 0, 0),
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
];

/// How a [`Series`] is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// A solid line through the points.
    Line,
    /// A filled circle at each point.
    Points,
    /// A solid line with a filled circle at each point.
    LinePoints,
    /// A dotted vertical line across the panel at the x of each point (the y values are ignored
    /// and never set the range).
    VerticalLines,
}

/// One line (or set of markers) of a panel.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Line colour.
    pub color: RGBColor,
    /// Line width in pixels.
    pub width: u32,
    /// `(x, y)` points in drawing order.
    pub points: Vec<(f64, f64)>,
    /// Whether the panel's y range is chosen to show this series fully.
    pub sets_range: bool,
    /// How the points are drawn.
    pub mark: Mark,
    /// Vertical interval bars `(x, low, high)` with caps, in the series colour.
    pub intervals: Vec<(f64, f64, f64)>,
}

impl Series {
    /// A series of width 2 that sets the panel's range.
    pub fn new(label: impl Into<String>, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            color,
            width: 2,
            points,
            sets_range: true,
            mark: Mark::Line,
            intervals: Vec::new(),
        }
    }

    /// Dotted vertical lines of width 1 at `xs` (events along the x axis).
    pub fn vertical_lines(label: impl Into<String>, color: RGBColor, xs: &[f64]) -> Self {
        Self {
            width: 1,
            sets_range: false,
            mark: Mark::VerticalLines,
            ..Self::new(label, color, xs.iter().map(|&x| (x, 0.0)).collect())
        }
    }

    /// The same series drawn as `mark`.
    pub fn with_mark(mut self, mark: Mark) -> Self {
        self.mark = mark;
        self
    }

    /// The same series with interval bars `(x, low, high)`.
    pub fn with_intervals(mut self, intervals: Vec<(f64, f64, f64)>) -> Self {
        self.intervals = intervals;
        self
    }

    /// The same series, clipped to the range of the others instead of setting it.
    pub fn clipped(mut self) -> Self {
        self.sets_range = false;
        self
    }
}

/// One chart of a figure.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Label of the y axis (with units).
    pub y_label: String,
    /// The lines drawn in this panel.
    pub series: Vec<Series>,
}

/// Panels stacked vertically, sharing the x axis.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Title above the first panel.
    pub title: String,
    /// Label of the x axis of every panel.
    pub x_label: String,
    /// The panels from top to bottom.
    pub panels: Vec<Panel>,
    /// Image size in pixels (width, height).
    pub size: (u32, u32),
    /// Margin added to both ends of the x range, as a fraction of its span (0 for time series
    /// that fill the panel).
    pub x_margin: f64,
}

/// Failure to draw or encode a figure.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The figure has no panels or no finite points at all.
    #[error("nothing to plot: {0}")]
    Empty(String),
    /// plotters failed (fonts, drawing).
    #[error("drawing failed: {0}")]
    Draw(String),
    /// The PNG encoder failed.
    #[error("PNG encoding failed: {0}")]
    Encode(String),
}

fn draw_err(e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// The smallest interval containing the finite values, widened by `margin` of its span on both
/// sides (or by a fixed amount when the span is zero).
fn padded_range(values: impl Iterator<Item = f64>, margin: f64) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return None;
    }
    let span = hi - lo;
    let pad = if span > 0.0 {
        margin * span
    } else {
        0.5 * lo.abs().max(1e-3)
    };
    Some((lo - pad, hi + pad))
}

/// The x range [`render_png`] gives every panel of `figure`: the finite x values of all its
/// series (vertical lines and interval bars included), widened by `x_margin` of their span on
/// both sides; `None` without a finite value.
pub fn x_range(figure: &Figure) -> Option<(f64, f64)> {
    let all_x = figure
        .panels
        .iter()
        .flat_map(|p| p.series.iter())
        .flat_map(|s| {
            s.points
                .iter()
                .map(|p| p.0)
                .chain(s.intervals.iter().map(|i| i.0))
        });
    padded_range(all_x, figure.x_margin)
}

/// The y range [`render_png`] gives `panel`: the finite y values (and interval ends) of its
/// series that set the range (of all its data series if none does), widened by 8 % of their
/// span on both sides; `None` without a finite value. Vertical lines never set it.
pub fn y_range(panel: &Panel) -> Option<(f64, f64)> {
    let data = || {
        panel
            .series
            .iter()
            .filter(|s| s.mark != Mark::VerticalLines)
    };
    let any_sets = data().any(|s| s.sets_range);
    let ranged = data().filter(|s| s.sets_range || !any_sets).flat_map(|s| {
        s.points
            .iter()
            .map(|p| p.1)
            .chain(s.intervals.iter().flat_map(|i| [i.1, i.2]))
    });
    padded_range(ranged, 0.08)
}

/// Draws the figure and returns it encoded as PNG.
pub fn render_png(figure: &Figure) -> Result<Vec<u8>, PlotError> {
    if figure.panels.is_empty() {
        return Err(PlotError::Empty("the figure has no panels".into()));
    }
    let (x0, x1) = x_range(figure).ok_or_else(|| PlotError::Empty("no finite x values".into()))?;

    let (w, h) = figure.size;
    let mut pixels = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        // The title at 24 px, or smaller (down to 12 px) so that it fits the width.
        let mut title_size = 24.0;
        while title_size > 12.0 {
            let style = TextStyle::from(("sans-serif", title_size).into_font());
            let (text_w, _) = root
                .estimate_text_size(&figure.title, &style)
                .map_err(draw_err)?;
            if text_w + 20 <= w {
                break;
            }
            title_size -= 1.0;
        }
        let root = root
            .titled(&figure.title, ("sans-serif", title_size))
            .map_err(draw_err)?;
        let areas = root.split_evenly((figure.panels.len(), 1));
        for (area, panel) in areas.iter().zip(&figure.panels) {
            draw_panel(area, panel, &figure.x_label, (x0, x1))?;
        }
        root.present().map_err(draw_err)?;
    }
    let mut png = Vec::new();
    PngEncoder::new(&mut png)
        .write_image(&pixels, w, h, ColorType::Rgb8)
        .map_err(|e| PlotError::Encode(e.to_string()))?;
    Ok(png)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    panel: &Panel,
    x_label: &str,
    (x0, x1): (f64, f64),
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let (y0, y1) = y_range(panel).unwrap_or((-1.0, 1.0));

    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(panel.y_label.as_str())
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(draw_err)?;
    for series in &panel.series {
        let color = series.color;
        let style = color.stroke_width(series.width);
        let finite = |&(x, y): &(f64, f64)| x.is_finite() && y.is_finite();
        match series.mark {
            Mark::VerticalLines => {
                let lines = series
                    .points
                    .iter()
                    .filter(|p| p.0.is_finite())
                    .map(|p| DashedPathElement::new(vec![(p.0, y0), (p.0, y1)], 2, 4, style));
                chart
                    .draw_series(lines)
                    .map_err(draw_err)?
                    .label(series.label.as_str())
                    .legend(move |(x, y)| {
                        DashedPathElement::new(
                            vec![(x, y), (x + 24, y)],
                            2,
                            4,
                            color.stroke_width(2),
                        )
                    });
                continue;
            }
            Mark::Line | Mark::LinePoints => {
                // Each run of finite points inside the y range is one line; points outside it
                // end the run, so a clipped series leaves the panel instead of running along its
                // border.
                let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
                for &(x, y) in &series.points {
                    let inside = finite(&(x, y)) && (y0..=y1).contains(&y);
                    match (inside, runs.last_mut()) {
                        (true, Some(run)) => run.push((x, y)),
                        (false, Some(run)) if !run.is_empty() => runs.push(Vec::new()),
                        _ => {}
                    }
                }
                for run in runs.into_iter().filter(|r| !r.is_empty()) {
                    chart
                        .draw_series(LineSeries::new(run, style))
                        .map_err(draw_err)?;
                }
            }
            Mark::Points => {}
        }
        if series.mark != Mark::Line {
            let inside = series
                .points
                .iter()
                .filter(|p| finite(p) && (y0..=y1).contains(&p.1));
            chart
                .draw_series(inside.map(|&p| Circle::new(p, 4, color.filled())))
                .map_err(draw_err)?;
        }
        let cap = 0.006 * (x1 - x0);
        for &(x, lo, hi) in series.intervals.iter().filter(|i| i.0.is_finite()) {
            let (lo, hi) = (lo.clamp(y0, y1), hi.clamp(y0, y1));
            let bar = [
                vec![(x, lo), (x, hi)],
                vec![(x - cap, lo), (x + cap, lo)],
                vec![(x - cap, hi), (x + cap, hi)],
            ];
            chart
                .draw_series(bar.into_iter().map(|p| PathElement::new(p, style)))
                .map_err(draw_err)?;
        }
        // The legend entry: an empty series that only carries the label: a line, a marker, or
        // both, like the series.
        let (line_end, radius) = match series.mark {
            Mark::Points => (12, 4),
            Mark::LinePoints => (24, 4),
            Mark::Line | Mark::VerticalLines => (24, 0),
        };
        let line_start = 24 - line_end;
        chart
            .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
            .map_err(draw_err)?
            .label(series.label.as_str())
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(line_start, 0), (line_end, 0)], color.stroke_width(3))
                    + Circle::new((12, 0), radius, color.filled())
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(draw_err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_a_png_and_rejects_empty_figures() {
        let points: Vec<(f64, f64)> = (0..100)
            .map(|i| (i as f64 * 0.01, (i as f64).sin()))
            .collect();
        let diverging: Vec<(f64, f64)> = (0..100)
            .map(|i| (i as f64 * 0.01, 1e9 * i as f64))
            .collect();
        let figure = Figure {
            title: "test".into(),
            x_label: "t [s]".into(),
            panels: vec![Panel {
                y_label: "y".into(),
                series: vec![
                    Series::new("sin", PALETTE[0], points),
                    Series::new("diverging", PALETTE[1], diverging).clipped(),
                ],
            }],
            size: (400, 300),
            x_margin: 0.0,
        };
        let png = render_png(&figure).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let empty = Figure {
            panels: vec![],
            ..figure
        };
        assert!(matches!(render_png(&empty), Err(PlotError::Empty(_))));
    }

    #[test]
    fn padded_range_skips_non_finite_values() {
        let r = padded_range([1.0, f64::NAN, 3.0, f64::INFINITY].into_iter(), 0.5);
        assert_eq!(r, Some((0.0, 4.0)));
        assert_eq!(padded_range([f64::NAN].into_iter(), 0.5), None);
    }
}
