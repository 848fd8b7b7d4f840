//! Categories on x, several groups side by side, each a mean with an interval
//! (points with error bars, or bars with error bars).

use super::axis::{draw_legend, Axis, Frame, Scale, Swatch, Ticks};
use super::canvas::{Canvas, Color, Rect};
use super::colors::series_color;
use super::{check_finite, Figure, PlotError};

/// One group (e.g. "deformable"): a mean and an interval per category.
#[derive(Clone, Debug)]
pub struct IntervalGroup {
    pub name: String,
    pub mean: Vec<f64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl IntervalGroup {
    pub fn new(name: &str, mean: Vec<f64>, lower: Vec<f64>, upper: Vec<f64>) -> IntervalGroup {
        IntervalGroup {
            name: name.to_string(),
            mean,
            lower,
            upper,
        }
    }
}

/// Marker style.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum IntervalStyle {
    /// Dot at the mean with an error bar.
    #[default]
    Points,
    /// Bar from 0 to the mean with an error bar (the y axis then includes 0).
    Bars,
}

/// Grouped means with intervals. All values must be finite (NaN refused) and
/// `lower <= upper`; each group needs one value per category.
#[derive(Clone, Debug, Default)]
pub struct IntervalPlot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub categories: Vec<String>,
    pub groups: Vec<IntervalGroup>,
    pub style: IntervalStyle,
}

impl IntervalPlot {
    pub fn new(title: &str, x_label: &str, y_label: &str, categories: &[&str]) -> IntervalPlot {
        IntervalPlot {
            title: title.to_string(),
            x_label: x_label.to_string(),
            y_label: y_label.to_string(),
            categories: categories.iter().map(|s| s.to_string()).collect(),
            ..IntervalPlot::default()
        }
    }
    pub fn group(mut self, g: IntervalGroup) -> IntervalPlot {
        self.groups.push(g);
        self
    }
    pub fn style(mut self, s: IntervalStyle) -> IntervalPlot {
        self.style = s;
        self
    }

    fn validate(&self) -> Result<(), PlotError> {
        if self.categories.is_empty() {
            return Err(PlotError::Empty("interval plot categories".into()));
        }
        if self.groups.is_empty() {
            return Err(PlotError::Empty("interval plot groups".into()));
        }
        let n = self.categories.len();
        for g in &self.groups {
            for (v, name) in [(&g.mean, "mean"), (&g.lower, "lower"), (&g.upper, "upper")] {
                let what = format!("group '{}' {}", g.name, name);
                if v.len() != n {
                    return Err(PlotError::LengthMismatch {
                        what,
                        expected: n,
                        found: v.len(),
                    });
                }
                check_finite(&what, v)?;
            }
            if let Some(i) = (0..n).find(|&i| g.lower[i] > g.upper[i]) {
                return Err(PlotError::InvalidParameter(format!(
                    "group '{}': lower {} > upper {} for category '{}'",
                    g.name, g.lower[i], g.upper[i], self.categories[i]
                )));
            }
        }
        Ok(())
    }
}

impl Figure for IntervalPlot {
    fn draw_into(&self, c: &mut Canvas, area: Rect) -> Result<(), PlotError> {
        self.validate()?;
        let bars = self.style == IntervalStyle::Bars;
        let (mut y0, mut y1) = if bars {
            (0.0f64, 0.0f64)
        } else {
            (f64::MAX, f64::MIN)
        };
        for g in &self.groups {
            for &v in g.lower.iter().chain(&g.upper).chain(&g.mean) {
                y0 = y0.min(v);
                y1 = y1.max(v);
            }
        }
        super::check_span("interval plot y", y0, y1)?;
        let mut ya = Axis::padded(y0, y1, 0.08, Scale::Linear);
        if bars && y0 >= 0.0 {
            ya.lo = 0.0;
        }
        let nc = self.categories.len();
        let cat_ticks: Vec<(f64, String)> = self
            .categories
            .iter()
            .enumerate()
            .map(|(k, s)| ((k as f64 + 0.5) / nc as f64, s.clone()))
            .collect();
        let fr = Frame::layout(
            area,
            &self.title,
            &self.x_label,
            &self.y_label,
            Ticks::Categorical(cat_ticks),
            Ticks::numeric(ya, 6),
            0.0,
            true,
        );
        fr.draw_grid(c);
        let p = fr.plot;
        let ng = self.groups.len();
        let slot = p.width() / nc as f64;
        let gw = 0.72 * slot / ng as f64;
        let lw = fr.sizes.line * 0.9;
        let cap = (gw * 0.18).min(8.0 * fr.sizes.line).max(3.0);
        let mut data_px = Vec::new();
        let py = |v: f64| fr.py(ya.frac(v));
        for (g, grp) in self.groups.iter().enumerate() {
            let col = series_color(g);
            for k in 0..nc {
                let cx = p.x0 + slot * (k as f64 + 0.5) + (g as f64 - (ng as f64 - 1.0) / 2.0) * gw;
                let (m, lo, hi) = (py(grp.mean[k]), py(grp.lower[k]), py(grp.upper[k]));
                if bars {
                    let base = py(0.0f64.max(ya.lo));
                    let r = Rect::new(cx - 0.42 * gw, m.min(base), cx + 0.42 * gw, m.max(base));
                    c.fill_rect(r, p, col.lerp(Color::WHITE, 0.35), 1.0);
                    c.stroke(
                        &[
                            (r.x0, r.y0),
                            (r.x1, r.y0),
                            (r.x1, r.y1),
                            (r.x0, r.y1),
                            (r.x0, r.y0),
                        ],
                        1.0,
                        p,
                        col,
                        1.0,
                    );
                    data_px.extend([(r.x0, r.y0), (r.x1, r.y0), (cx, r.y0)]);
                }
                let bar_col = if bars { Color::DARK } else { col };
                c.stroke(&[(cx, lo), (cx, hi)], lw, p, bar_col, 1.0);
                c.stroke(&[(cx - cap, lo), (cx + cap, lo)], lw, p, bar_col, 1.0);
                c.stroke(&[(cx - cap, hi), (cx + cap, hi)], lw, p, bar_col, 1.0);
                if !bars {
                    c.fill_circle(cx, m, 2.4 * fr.sizes.line, p, col, 1.0);
                }
                data_px.extend([(cx, lo), (cx, hi), (cx, m), (cx, (lo + hi) / 2.0)]);
            }
        }
        fr.draw_axes(c);
        let entries: Vec<(String, Swatch)> = self
            .groups
            .iter()
            .enumerate()
            .map(|(g, grp)| {
                let col = series_color(g);
                let sw = if bars {
                    Swatch::Patch {
                        color: col.lerp(Color::WHITE, 0.35),
                        alpha: 1.0,
                    }
                } else {
                    Swatch::Marker { color: col }
                };
                (grp.name.clone(), sw)
            })
            .collect();
        draw_legend(c, &fr, &entries, &data_px);
        Ok(())
    }
}
