//! Line plots with optional shaded bands, linear or log-10 y axis.

use super::axis::{draw_legend, Axis, Frame, Scale, Swatch, Ticks};
use super::canvas::{Canvas, Rect};
use super::colors::series_color;
use super::{check_finite, Figure, PlotError};

/// Alpha of the shaded bands.
pub(crate) const BAND_ALPHA: f32 = 0.22;

/// One named curve, drawn in the order of its points, optionally with a band.
#[derive(Clone, Debug)]
pub struct Series {
    pub name: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// (lower, upper), same length as `x`, with lower <= upper pointwise.
    pub band: Option<(Vec<f64>, Vec<f64>)>,
}

impl Series {
    pub fn new(name: &str, x: Vec<f64>, y: Vec<f64>) -> Series {
        Series {
            name: name.to_string(),
            x,
            y,
            band: None,
        }
    }
    /// Builder: adds a shaded band (e.g. a 95% interval).
    pub fn with_band(mut self, lower: Vec<f64>, upper: Vec<f64>) -> Series {
        self.band = Some((lower, upper));
        self
    }
}

/// Several series against a common x axis.
///
/// Rules: every value must be finite (NaN or infinity is refused with
/// [`PlotError::NonFinite`]). With [`Scale::Log10`], every `y` must be > 0 (else
/// [`PlotError::NonPositiveOnLog`]); band *upper* bounds must be > 0 as well, while band
/// *lower* bounds <= 0 are allowed and clipped: the band then extends to the bottom edge
/// of the plot. The y range is taken from the positive values only.
#[derive(Clone, Debug, Default)]
pub struct LinePlot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub y_scale: Scale,
    /// Linear by default; with [`Scale::Log10`] every `x` must be > 0.
    pub x_scale: Scale,
    pub series: Vec<Series>,
}

impl LinePlot {
    pub fn new(title: &str, x_label: &str, y_label: &str) -> LinePlot {
        LinePlot {
            title: title.to_string(),
            x_label: x_label.to_string(),
            y_label: y_label.to_string(),
            ..LinePlot::default()
        }
    }
    /// Builder: sets the y scale.
    pub fn y_scale(mut self, s: Scale) -> LinePlot {
        self.y_scale = s;
        self
    }
    /// Builder: sets the x scale (log-log work-precision plots).
    pub fn x_scale(mut self, s: Scale) -> LinePlot {
        self.x_scale = s;
        self
    }
    /// Builder: adds a series.
    pub fn series(mut self, s: Series) -> LinePlot {
        self.series.push(s);
        self
    }

    fn validate(&self) -> Result<(), PlotError> {
        if self.series.is_empty() {
            return Err(PlotError::Empty("line plot has no series".into()));
        }
        for s in &self.series {
            let what = |p: &str| format!("series '{}' {}", s.name, p);
            if s.x.is_empty() {
                return Err(PlotError::Empty(what("x")));
            }
            if s.y.len() != s.x.len() {
                return Err(PlotError::LengthMismatch {
                    what: what("y"),
                    expected: s.x.len(),
                    found: s.y.len(),
                });
            }
            check_finite(&what("x"), &s.x)?;
            check_finite(&what("y"), &s.y)?;
            if self.x_scale == Scale::Log10 {
                if let Some(i) = s.x.iter().position(|&v| v <= 0.0) {
                    return Err(PlotError::NonPositiveOnLog {
                        what: what("x"),
                        index: i,
                        value: s.x[i],
                    });
                }
            }
            if self.y_scale == Scale::Log10 {
                if let Some(i) = s.y.iter().position(|&v| v <= 0.0) {
                    return Err(PlotError::NonPositiveOnLog {
                        what: what("y"),
                        index: i,
                        value: s.y[i],
                    });
                }
            }
            if let Some((lo, hi)) = &s.band {
                for (b, name) in [(lo, "band lower"), (hi, "band upper")] {
                    if b.len() != s.x.len() {
                        return Err(PlotError::LengthMismatch {
                            what: what(name),
                            expected: s.x.len(),
                            found: b.len(),
                        });
                    }
                    check_finite(&what(name), b)?;
                }
                if let Some(i) = (0..lo.len()).find(|&i| lo[i] > hi[i]) {
                    return Err(PlotError::InvalidParameter(format!(
                        "{}: lower {} > upper {} at index {}",
                        what("band"),
                        lo[i],
                        hi[i],
                        i
                    )));
                }
                if self.y_scale == Scale::Log10 {
                    if let Some(i) = hi.iter().position(|&v| v <= 0.0) {
                        return Err(PlotError::NonPositiveOnLog {
                            what: what("band upper"),
                            index: i,
                            value: hi[i],
                        });
                    }
                }
            }
        }
        Ok(())
    }
}

impl Figure for LinePlot {
    fn draw_into(&self, c: &mut Canvas, area: Rect) -> Result<(), PlotError> {
        self.validate()?;
        let log = self.y_scale == Scale::Log10;
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for s in &self.series {
            for &v in &s.x {
                x0 = x0.min(v);
                x1 = x1.max(v);
            }
            let band = s.band.iter().flat_map(|(l, u)| l.iter().chain(u.iter()));
            for &v in s.y.iter().chain(band) {
                if !log || v > 0.0 {
                    y0 = y0.min(v);
                    y1 = y1.max(v);
                }
            }
        }
        super::check_span("line plot x", x0, x1)?;
        super::check_span("line plot y", y0, y1)?;
        let xlog = self.x_scale == Scale::Log10;
        let xa = Axis::padded(x0, x1, if xlog { 0.05 } else { 0.0 }, self.x_scale);
        let ya = Axis::padded(y0, y1, 0.05, self.y_scale);
        let fr = Frame::layout(
            area,
            &self.title,
            &self.x_label,
            &self.y_label,
            Ticks::numeric(xa, if xlog { 10 } else { 7 }),
            Ticks::numeric(ya, if log { 10 } else { 6 }),
            0.0,
            true,
        );
        fr.draw_grid(c);
        let p = fr.plot;
        let below = p.y1 + 4.0 * fr.sizes.line;
        let py = |v: f64| {
            if log && v <= 0.0 {
                below
            } else {
                fr.py(ya.frac(v))
            }
        };
        let mut data_px = Vec::new();
        for (k, s) in self.series.iter().enumerate() {
            if let Some((lo, hi)) = &s.band {
                let mut poly: Vec<(f64, f64)> =
                    s.x.iter()
                        .zip(hi)
                        .map(|(&x, &v)| (fr.px(xa.frac(x)), py(v)))
                        .collect();
                poly.extend(
                    s.x.iter()
                        .zip(lo)
                        .rev()
                        .map(|(&x, &v)| (fr.px(xa.frac(x)), py(v))),
                );
                data_px.extend(poly.iter().copied());
                c.fill_polygon(&poly, p, series_color(k), BAND_ALPHA);
            }
        }
        for (k, s) in self.series.iter().enumerate() {
            let pts: Vec<(f64, f64)> =
                s.x.iter()
                    .zip(&s.y)
                    .map(|(&x, &y)| (fr.px(xa.frac(x)), py(y)))
                    .collect();
            if pts.len() == 1 {
                c.fill_circle(
                    pts[0].0,
                    pts[0].1,
                    2.0 * fr.sizes.line,
                    p,
                    series_color(k),
                    1.0,
                );
            } else {
                c.stroke(&pts, fr.sizes.line, p, series_color(k), 1.0);
            }
            // Densify along segments so the legend avoids lines, not just vertices.
            for w in pts.windows(2) {
                for t in 0..8 {
                    let t = t as f64 / 8.0;
                    data_px.push((
                        w[0].0 + t * (w[1].0 - w[0].0),
                        w[0].1 + t * (w[1].1 - w[0].1),
                    ));
                }
            }
            data_px.extend(pts);
        }
        fr.draw_axes(c);
        let entries: Vec<(String, Swatch)> = self
            .series
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.name.is_empty())
            .map(|(k, s)| {
                let col = series_color(k);
                (
                    s.name.clone(),
                    Swatch::Line {
                        color: col,
                        band: s.band.as_ref().map(|_| (col, BAND_ALPHA)),
                    },
                )
            })
            .collect();
        draw_legend(c, &fr, &entries, &data_px);
        Ok(())
    }
}
