//! Figure drawing: PNG line plots with bands, heat maps with a contour line, grouped
//! means with intervals, overlaid histograms, and grids of panels.
//!
//! Self-contained: a small anti-aliased rasteriser (polygons via `ab_glyph_rasterizer`),
//! text with the embedded DejaVu Sans font
//! (`DejaVuSans.ttf`, licence in `DejaVuSans-LICENSE.txt`; no system fonts are read),
//! PNG encoding with the `png` crate. Output is deterministic: the same input gives the
//! same bytes.
//!
//! ```ignore
//! use epithelium::io::plot::{Figure, LinePlot, Series};
//! let t: Vec<f64> = (0..50).map(|k| k as f64).collect();
//! let m: Vec<f64> = t.iter().map(|t| (t / 10.0).sin()).collect();
//! let lo = m.iter().map(|v| v - 0.1).collect();
//! let hi = m.iter().map(|v| v + 0.1).collect();
//! LinePlot::new("Mean curvature", "time", "H")
//!     .series(Series::new("deformable", t, m).with_band(lo, hi))
//!     .save_png("curvature.png", 800, 600)?; // Figure::save_png
//! ```
//!
//! # Data rules
//! * Empty inputs and mismatched lengths are errors; so is an interval or band with
//!   lower > upper.
//! * NaN and infinite values are refused ([`PlotError::NonFinite`]), except NaN cells
//!   of a [`HeatMap`], which mean "no data" (drawn grey, no contour through them).
//! * Log-10 axes ([`Scale::Log10`], line plots): y values and band upper bounds must be
//!   strictly positive ([`PlotError::NonPositiveOnLog`]); band lower bounds <= 0 are
//!   clipped to the bottom of the plot.
//! * Labels accept `^{...}` (superscript) and `_{...}` (subscript).
//! * Files are written atomically (temporary file in the same folder, then rename);
//!   errors name the path.

mod axis;
mod canvas;
mod colors;
mod heatmap;
mod histogram;
mod intervals;
mod line;
mod text;

#[cfg(test)]
mod tests;

pub use axis::Scale;
pub use canvas::{Canvas, Color, Rect};
pub use colors::{series_color, ColorMap, PALETTE};
pub use heatmap::{contour_segments, HeatMap, CONTOUR_COLOR};
pub use histogram::{HistGroup, Histogram};
pub use intervals::{IntervalGroup, IntervalPlot, IntervalStyle};
pub use line::{LinePlot, Series};

use std::fmt;
use std::path::{Path, PathBuf};

/// Smallest and largest accepted image side, in pixels.
pub(crate) const MIN_SIDE: u32 = 64;
pub(crate) const MAX_SIDE: u32 = 16384;

/// Everything that can go wrong while drawing or writing a figure.
#[derive(Debug)]
pub enum PlotError {
    /// A required input is empty (names it).
    Empty(String),
    /// Two inputs that must have the same length do not.
    LengthMismatch {
        what: String,
        expected: usize,
        found: usize,
    },
    /// A NaN or infinite value where a finite one is required.
    NonFinite { what: String, index: usize },
    /// A value <= 0 that would be drawn on a log axis.
    NonPositiveOnLog {
        what: String,
        index: usize,
        value: f64,
    },
    /// Image size outside [`MIN_SIDE`, `MAX_SIDE`].
    InvalidSize { width: u32, height: u32 },
    /// Any other inconsistent parameter (explained).
    InvalidParameter(String),
    /// The output file could not be written.
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// PNG encoding failed.
    Encode(String),
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlotError::Empty(w) => write!(f, "empty input: {w}"),
            PlotError::LengthMismatch {
                what,
                expected,
                found,
            } => {
                write!(
                    f,
                    "length mismatch: {what} has {found} values, expected {expected}"
                )
            }
            PlotError::NonFinite { what, index } => {
                write!(
                    f,
                    "non-finite value (NaN or infinity) in {what} at index {index}"
                )
            }
            PlotError::NonPositiveOnLog { what, index, value } => write!(
                f,
                "value {value} <= 0 in {what} at index {index} cannot be drawn on a log axis"
            ),
            PlotError::InvalidSize { width, height } => write!(
                f,
                "invalid image size {width}x{height} (each side must be in {MIN_SIDE}..={MAX_SIDE})"
            ),
            PlotError::InvalidParameter(s) => write!(f, "invalid parameter: {s}"),
            PlotError::Io { path, source } => {
                write!(f, "cannot write '{}': {source}", path.display())
            }
            PlotError::Encode(s) => write!(f, "PNG encoding failed: {s}"),
        }
    }
}

impl std::error::Error for PlotError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            PlotError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

fn check_finite(what: &str, v: &[f64]) -> Result<(), PlotError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(PlotError::NonFinite {
            what: what.to_string(),
            index,
        }),
        None => Ok(()),
    }
}

/// Refuses data ranges whose width overflows (e.g. values near ±1e308).
fn check_span(what: &str, lo: f64, hi: f64) -> Result<(), PlotError> {
    if (hi - lo).is_finite() {
        Ok(())
    } else {
        Err(PlotError::InvalidParameter(format!(
            "{what} range {lo}..{hi} is too wide to draw"
        )))
    }
}

/// Largest accepted number of bins along one axis of a histogram.
pub(crate) const MAX_BINS: usize = 100_000;

fn check_size(width: u32, height: u32) -> Result<(), PlotError> {
    if (MIN_SIDE..=MAX_SIDE).contains(&width) && (MIN_SIDE..=MAX_SIDE).contains(&height) {
        Ok(())
    } else {
        Err(PlotError::InvalidSize { width, height })
    }
}

/// Anything that can be drawn into a rectangle of a canvas.
pub trait Figure {
    /// Draws the figure (frame, labels, data) inside `area` of `canvas`.
    fn draw_into(&self, canvas: &mut Canvas, area: Rect) -> Result<(), PlotError>;

    /// Renders to a new white canvas of the given size.
    fn render(&self, width: u32, height: u32) -> Result<Canvas, PlotError> {
        check_size(width, height)?;
        if !text::font_ok() {
            return Err(PlotError::InvalidParameter(
                "embedded font failed to load".into(),
            ));
        }
        let mut c = Canvas::new(width, height, Color::WHITE);
        let r = c.full_rect();
        self.draw_into(&mut c, r)?;
        Ok(c)
    }

    /// Renders and encodes as PNG bytes.
    fn png_bytes(&self, width: u32, height: u32) -> Result<Vec<u8>, PlotError> {
        self.render(width, height)?.encode_png()
    }

    /// Renders and writes a PNG file atomically (temporary file + rename).
    fn save_png(&self, path: impl AsRef<Path>, width: u32, height: u32) -> Result<(), PlotError>
    where
        Self: Sized,
    {
        let bytes = self.png_bytes(width, height)?;
        canvas::write_atomic(path.as_ref(), &bytes)
    }
}

/// Any of the plot kinds, for use in [`Panels`].
#[derive(Clone, Debug)]
pub enum Plot {
    Line(LinePlot),
    Heat(HeatMap),
    Intervals(IntervalPlot),
    Hist(Histogram),
}

impl Figure for Plot {
    fn draw_into(&self, c: &mut Canvas, area: Rect) -> Result<(), PlotError> {
        match self {
            Plot::Line(p) => p.draw_into(c, area),
            Plot::Heat(p) => p.draw_into(c, area),
            Plot::Intervals(p) => p.draw_into(c, area),
            Plot::Hist(p) => p.draw_into(c, area),
        }
    }
}

impl From<LinePlot> for Plot {
    fn from(p: LinePlot) -> Plot {
        Plot::Line(p)
    }
}
impl From<HeatMap> for Plot {
    fn from(p: HeatMap) -> Plot {
        Plot::Heat(p)
    }
}
impl From<IntervalPlot> for Plot {
    fn from(p: IntervalPlot) -> Plot {
        Plot::Intervals(p)
    }
}
impl From<Histogram> for Plot {
    fn from(p: Histogram) -> Plot {
        Plot::Hist(p)
    }
}

/// A `rows` x `cols` grid of equal panels filled row by row, with an optional overall
/// title. Fewer plots than cells leave the last cells blank; more is an error.
#[derive(Clone, Debug)]
pub struct Panels {
    pub rows: usize,
    pub cols: usize,
    pub title: String,
    pub plots: Vec<Plot>,
}

impl Panels {
    pub fn new(rows: usize, cols: usize, title: &str) -> Panels {
        Panels {
            rows,
            cols,
            title: title.to_string(),
            plots: Vec::new(),
        }
    }
    /// Builder: appends the next panel.
    pub fn push(mut self, p: impl Into<Plot>) -> Panels {
        self.plots.push(p.into());
        self
    }
    /// Pixel rectangle of panel `k` (row-major) inside `area`.
    pub fn cell(&self, area: Rect, k: usize) -> Rect {
        let top = if self.title.is_empty() {
            0.0
        } else {
            let sz = axis::Sizes::for_rect(&area);
            text::line_height(sz.title * 1.1) + 2.0 * sz.pad
        };
        let w = area.width() / self.cols as f64;
        let h = (area.height() - top) / self.rows as f64;
        let (r, c) = (k / self.cols, k % self.cols);
        // A small gutter between neighbouring panels.
        let g = if self.cols > 1 || self.rows > 1 {
            (0.015 * area.width().min(area.height())).round()
        } else {
            0.0
        };
        Rect::new(
            (area.x0 + c as f64 * w).round() + if c > 0 { g } else { 0.0 },
            (area.y0 + top + r as f64 * h).round(),
            (area.x0 + (c + 1) as f64 * w).round() - if c + 1 < self.cols { g } else { 0.0 },
            (area.y0 + top + (r + 1) as f64 * h).round() - if r + 1 < self.rows { g } else { 0.0 },
        )
    }
}

impl Figure for Panels {
    fn draw_into(&self, c: &mut Canvas, area: Rect) -> Result<(), PlotError> {
        if self.rows == 0 || self.cols == 0 {
            return Err(PlotError::InvalidParameter(
                "panel grid needs rows >= 1 and cols >= 1".into(),
            ));
        }
        if self.plots.is_empty() {
            return Err(PlotError::Empty("panel grid has no plots".into()));
        }
        if self.plots.len() > self.rows * self.cols {
            return Err(PlotError::InvalidParameter(format!(
                "{} plots do not fit a {}x{} grid",
                self.plots.len(),
                self.rows,
                self.cols
            )));
        }
        for (k, p) in self.plots.iter().enumerate() {
            let cell = self.cell(area, k);
            if cell.width() < 120.0 || cell.height() < 100.0 {
                return Err(PlotError::InvalidParameter(format!(
                    "panel {k} is only {}x{} px; use a larger image",
                    cell.width(),
                    cell.height()
                )));
            }
            p.draw_into(c, cell)?;
        }
        if !self.title.is_empty() {
            let sz = axis::Sizes::for_rect(&area);
            text::draw_text(
                c,
                &self.title,
                (area.x0 + area.x1) / 2.0,
                area.y0 + sz.pad,
                sz.title * 1.1,
                Color::BLACK,
                text::HAlign::Center,
                text::VAlign::Top,
            );
        }
        Ok(())
    }
}
