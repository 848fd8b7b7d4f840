//! 1D histograms of several overlaid, semi-transparent groups.

use super::axis::{draw_legend, Axis, Frame, Scale, Swatch, Ticks};
use super::canvas::{Canvas, Rect};
use super::colors::series_color;
use super::{check_finite, Figure, PlotError};

/// Alpha of the histogram fills.
pub(crate) const HIST_ALPHA: f32 = 0.40;

/// One group of raw values.
#[derive(Clone, Debug)]
pub struct HistGroup {
    pub name: String,
    pub values: Vec<f64>,
}

impl HistGroup {
    pub fn new(name: &str, values: Vec<f64>) -> HistGroup {
        HistGroup {
            name: name.to_string(),
            values,
        }
    }
}

/// Overlaid histograms on common, equal-width bins.
///
/// All values must be finite (NaN refused). With `range: Some((lo, hi))` values outside
/// [lo, hi] are ignored (hi itself falls in the last bin); `None` uses the min and max
/// of all groups. With `density` each group is normalised to unit area (count / (n * width),
/// n = values of that group inside the range), so groups of different sizes compare.
#[derive(Clone, Debug)]
pub struct Histogram {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub groups: Vec<HistGroup>,
    pub bins: usize,
    pub range: Option<(f64, f64)>,
    pub density: bool,
}

impl Histogram {
    pub fn new(title: &str, x_label: &str, y_label: &str, bins: usize) -> Histogram {
        Histogram {
            title: title.to_string(),
            x_label: x_label.to_string(),
            y_label: y_label.to_string(),
            groups: Vec::new(),
            bins,
            range: None,
            density: false,
        }
    }
    pub fn group(mut self, g: HistGroup) -> Histogram {
        self.groups.push(g);
        self
    }

    /// Bin edges and, per group, the bin heights (counts or densities).
    pub fn bin(&self) -> Result<(Vec<f64>, Vec<Vec<f64>>), PlotError> {
        if self.groups.is_empty() {
            return Err(PlotError::Empty("histogram groups".into()));
        }
        if self.bins == 0 || self.bins > super::MAX_BINS {
            return Err(PlotError::InvalidParameter(format!(
                "histogram needs 1..={} bins, got {}",
                super::MAX_BINS,
                self.bins
            )));
        }
        for g in &self.groups {
            if g.values.is_empty() {
                return Err(PlotError::Empty(format!("histogram group '{}'", g.name)));
            }
            check_finite(&format!("histogram group '{}'", g.name), &g.values)?;
        }
        let (lo, hi) = match self.range {
            Some((lo, hi)) => {
                if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                    return Err(PlotError::InvalidParameter(format!(
                        "histogram range ({lo}, {hi}) must be finite and increasing"
                    )));
                }
                (lo, hi)
            }
            None => {
                let all = self.groups.iter().flat_map(|g| g.values.iter().copied());
                let (lo, hi) = all.fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
                if hi > lo {
                    (lo, hi)
                } else {
                    (lo - 0.5, hi + 0.5)
                }
            }
        };
        super::check_span("histogram", lo, hi)?;
        let n = self.bins;
        let w = (hi - lo) / n as f64;
        let edges: Vec<f64> = (0..=n).map(|k| lo + k as f64 * w).collect();
        let mut heights = Vec::new();
        for g in &self.groups {
            let mut h = vec![0.0; n];
            let mut inside = 0usize;
            for &v in &g.values {
                if v < lo || v > hi {
                    continue;
                }
                h[(((v - lo) / w) as usize).min(n - 1)] += 1.0;
                inside += 1;
            }
            if self.density && inside > 0 {
                h.iter_mut().for_each(|c| *c /= inside as f64 * w);
            }
            heights.push(h);
        }
        Ok((edges, heights))
    }
}

impl Figure for Histogram {
    fn draw_into(&self, c: &mut Canvas, area: Rect) -> Result<(), PlotError> {
        let (edges, heights) = self.bin()?;
        let ymax = heights.iter().flatten().fold(0.0f64, |m, &v| m.max(v));
        let ymax = if ymax > 0.0 { ymax } else { 1.0 };
        let xa = Axis::padded(edges[0], edges[edges.len() - 1], 0.02, Scale::Linear);
        let ya = Axis {
            lo: 0.0,
            hi: ymax * 1.08,
            scale: Scale::Linear,
        };
        let fr = Frame::layout(
            area,
            &self.title,
            &self.x_label,
            &self.y_label,
            Ticks::numeric(xa, 7),
            Ticks::numeric(ya, 6),
            0.0,
            true,
        );
        fr.draw_grid(c);
        let p = fr.plot;
        let mut data_px = Vec::new();
        for (g, h) in heights.iter().enumerate() {
            let col = series_color(g);
            let mut bars = Vec::new();
            let mut outline = vec![(fr.px(xa.frac(edges[0])), fr.py(0.0))];
            for (k, &v) in h.iter().enumerate() {
                let (x0, x1) = (fr.px(xa.frac(edges[k])), fr.px(xa.frac(edges[k + 1])));
                let y = fr.py(ya.frac(v));
                if v > 0.0 {
                    bars.push(vec![(x0, y), (x1, y), (x1, fr.py(0.0)), (x0, fr.py(0.0))]);
                }
                outline.push((x0, y));
                outline.push((x1, y));
                let mut yy = y;
                while yy <= p.y1 {
                    data_px.push(((x0 + x1) / 2.0, yy));
                    yy += 4.0;
                }
            }
            outline.push((fr.px(xa.frac(edges[edges.len() - 1])), fr.py(0.0)));
            c.fill_polygons(&bars, p, col, HIST_ALPHA);
            c.stroke(&outline, fr.sizes.line * 0.75, p, col, 1.0);
        }
        fr.draw_axes(c);
        let entries: Vec<(String, Swatch)> = self
            .groups
            .iter()
            .enumerate()
            .map(|(g, grp)| {
                (
                    grp.name.clone(),
                    Swatch::Patch {
                        color: series_color(g),
                        alpha: HIST_ALPHA,
                    },
                )
            })
            .collect();
        draw_legend(c, &fr, &entries, &data_px);
        Ok(())
    }
}
