//! Heat maps (diverging or sequential) with an optional contour line, and 2D histograms.

use super::axis::{Axis, Frame, Scale, Ticks};
use super::canvas::{stroke_polygons, Canvas, Color, Rect};
use super::colors::ColorMap;
use super::text::{self, HAlign, VAlign};
use super::{check_finite, Figure, PlotError};

/// Colour of the contour line.
pub const CONTOUR_COLOR: Color = Color(0, 0, 0);

/// A value grid drawn as coloured cells.
///
/// `values[j * x.len() + i]` is the value at `(x[i], y[j])` (row-major, `y` rows).
/// Coordinates are cell centres and must be strictly increasing, at least two of each;
/// cell edges lie midway between neighbours (the outer cells extend by half a spacing).
///
/// NaN values mean "no data": such cells are drawn light grey, ignored for the colour
/// range and for the contour. Infinite values are refused.
#[derive(Clone, Debug)]
pub struct HeatMap {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Label of the colour bar.
    pub value_label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub values: Vec<f64>,
    pub colormap: ColorMap,
    /// Colour range (lo, hi). `None`: for [`ColorMap::Diverging`] the symmetric range
    /// [-m, m] with m = max |value|; for [`ColorMap::Sequential`] [min, max].
    /// A diverging range must satisfy lo < 0 < hi; white stays at 0 (two-slope).
    /// Values outside the range get the end colours.
    pub range: Option<(f64, f64)>,
    /// Level of the contour line (marching squares with linear interpolation), or none.
    pub contour: Option<f64>,
}

impl HeatMap {
    /// Diverging heat map centred on 0 with the zero contour drawn.
    pub fn new(x: Vec<f64>, y: Vec<f64>, values: Vec<f64>) -> HeatMap {
        HeatMap {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            value_label: String::new(),
            x,
            y,
            values,
            colormap: ColorMap::Diverging,
            range: None,
            contour: Some(0.0),
        }
    }

    /// Builder: sets title and axis labels.
    pub fn labels(mut self, title: &str, x_label: &str, y_label: &str, value_label: &str) -> Self {
        self.title = title.to_string();
        self.x_label = x_label.to_string();
        self.y_label = y_label.to_string();
        self.value_label = value_label.to_string();
        self
    }

    /// 2D histogram of points (xs[k], ys[k]) on `nx` x `ny` equal bins over the given
    /// ranges, sequential colour map, no contour. Points outside the ranges are ignored
    /// (the upper edge is included); NaN coordinates are refused. With `density`, cells
    /// hold count / (N * bin area) where N counts the points inside the ranges.
    pub fn histogram2d(
        xs: &[f64],
        ys: &[f64],
        x_range: (f64, f64),
        nx: usize,
        y_range: (f64, f64),
        ny: usize,
        density: bool,
    ) -> Result<HeatMap, PlotError> {
        if xs.is_empty() {
            return Err(PlotError::Empty("2D histogram points".into()));
        }
        if xs.len() != ys.len() {
            return Err(PlotError::LengthMismatch {
                what: "2D histogram y coordinates".into(),
                expected: xs.len(),
                found: ys.len(),
            });
        }
        check_finite("2D histogram x", xs)?;
        check_finite("2D histogram y", ys)?;
        check_finite(
            "2D histogram ranges",
            &[x_range.0, x_range.1, y_range.0, y_range.1],
        )?;
        if nx < 2
            || ny < 2
            || nx > super::MAX_BINS
            || ny > super::MAX_BINS
            || nx * ny > 10_000_000
            || x_range.1 <= x_range.0
            || y_range.1 <= y_range.0
        {
            return Err(PlotError::InvalidParameter(format!(
                "2D histogram needs 2..={} bins per axis (at most 10^7 cells) and increasing ranges",
                super::MAX_BINS
            )));
        }
        super::check_span("2D histogram x", x_range.0, x_range.1)?;
        super::check_span("2D histogram y", y_range.0, y_range.1)?;
        let dx = (x_range.1 - x_range.0) / nx as f64;
        let dy = (y_range.1 - y_range.0) / ny as f64;
        let mut counts = vec![0.0; nx * ny];
        let mut n = 0usize;
        for (&px, &py) in xs.iter().zip(ys) {
            if px < x_range.0 || px > x_range.1 || py < y_range.0 || py > y_range.1 {
                continue;
            }
            let i = (((px - x_range.0) / dx) as usize).min(nx - 1);
            let j = (((py - y_range.0) / dy) as usize).min(ny - 1);
            counts[j * nx + i] += 1.0;
            n += 1;
        }
        if density && n > 0 {
            let norm = 1.0 / (n as f64 * dx * dy);
            counts.iter_mut().for_each(|c| *c *= norm);
        }
        let x = (0..nx).map(|i| x_range.0 + (i as f64 + 0.5) * dx).collect();
        let y = (0..ny).map(|j| y_range.0 + (j as f64 + 0.5) * dy).collect();
        let mut h = HeatMap::new(x, y, counts);
        h.colormap = ColorMap::Sequential;
        h.contour = None;
        h.value_label = if density {
            "density".into()
        } else {
            "count".into()
        };
        Ok(h)
    }

    fn validate(&self) -> Result<(), PlotError> {
        let (nx, ny) = (self.x.len(), self.y.len());
        if nx == 0 || ny == 0 || self.values.is_empty() {
            return Err(PlotError::Empty("heat map grid".into()));
        }
        if nx < 2 || ny < 2 {
            return Err(PlotError::InvalidParameter(
                "heat map needs at least 2 x and 2 y coordinates".into(),
            ));
        }
        if self.values.len() != nx * ny {
            return Err(PlotError::LengthMismatch {
                what: "heat map values (x.len() * y.len())".into(),
                expected: nx * ny,
                found: self.values.len(),
            });
        }
        check_finite("heat map x", &self.x)?;
        check_finite("heat map y", &self.y)?;
        if !self.x.windows(2).all(|w| w[1] > w[0]) || !self.y.windows(2).all(|w| w[1] > w[0]) {
            return Err(PlotError::InvalidParameter(
                "heat map coordinates must be strictly increasing".into(),
            ));
        }
        super::check_span("heat map x", self.x[0], self.x[nx - 1])?;
        super::check_span("heat map y", self.y[0], self.y[ny - 1])?;
        if let Some(i) = self.values.iter().position(|v| v.is_infinite()) {
            return Err(PlotError::NonFinite {
                what: "heat map values".into(),
                index: i,
            });
        }
        if let Some(l) = self.contour {
            if !l.is_finite() {
                return Err(PlotError::InvalidParameter(
                    "contour level must be finite".into(),
                ));
            }
        }
        Ok(())
    }

    /// The colour range actually used.
    fn color_range(&self) -> Result<(f64, f64), PlotError> {
        let finite = self.values.iter().copied().filter(|v| v.is_finite());
        match (self.range, self.colormap) {
            (Some((lo, hi)), cm) => {
                if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                    return Err(PlotError::InvalidParameter(format!(
                        "heat map range ({lo}, {hi}) must be finite and increasing"
                    )));
                }
                if cm == ColorMap::Diverging && !(lo < 0.0 && hi > 0.0) {
                    return Err(PlotError::InvalidParameter(format!(
                        "diverging range ({lo}, {hi}) must contain 0 strictly inside"
                    )));
                }
                Ok((lo, hi))
            }
            (None, ColorMap::Diverging) => {
                let m = finite.fold(0.0f64, |m, v| m.max(v.abs()));
                super::check_span("heat map values", -m, m)?;
                let m = if m > 0.0 { m } else { 1.0 };
                Ok((-m, m))
            }
            (None, ColorMap::Sequential) => {
                let (lo, hi) = finite.fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
                if lo > hi {
                    Ok((0.0, 1.0))
                } else if !(hi - lo).is_finite() {
                    Err(PlotError::InvalidParameter(
                        "heat map values span too wide a range".into(),
                    ))
                } else if hi > lo {
                    Ok((lo, hi))
                } else {
                    Ok((lo - 0.5, hi + 0.5))
                }
            }
        }
    }
}

/// Position in [0, 1] along the colour map for value v.
fn norm(cm: ColorMap, lo: f64, hi: f64, v: f64) -> f64 {
    match cm {
        ColorMap::Sequential => (v - lo) / (hi - lo),
        ColorMap::Diverging => {
            if v < 0.0 {
                0.5 - 0.5 * v / lo
            } else {
                0.5 + 0.5 * v / hi
            }
        }
    }
    .clamp(0.0, 1.0)
}

fn edges(c: &[f64]) -> Vec<f64> {
    let n = c.len();
    let mut e = Vec::with_capacity(n + 1);
    e.push(c[0] - (c[1] - c[0]) / 2.0);
    for k in 0..n - 1 {
        e.push((c[k] + c[k + 1]) / 2.0);
    }
    e.push(c[n - 1] + (c[n - 1] - c[n - 2]) / 2.0);
    e
}

/// Marching squares: line segments (in data coordinates) of the level set `v = level`
/// of the grid, with linear interpolation along cell edges. Cells with a NaN corner
/// are skipped. Saddles are resolved with the cell-centre average.
pub fn contour_segments(
    x: &[f64],
    y: &[f64],
    values: &[f64],
    level: f64,
) -> Vec<((f64, f64), (f64, f64))> {
    let nx = x.len();
    let mut segs = Vec::new();
    if nx < 2 || y.len() < 2 || values.len() != nx * y.len() {
        return segs;
    }
    let v = |i: usize, j: usize| values[j * nx + i];
    for j in 0..y.len() - 1 {
        for i in 0..nx - 1 {
            // Corners counter-clockwise: 0 (i,j), 1 (i+1,j), 2 (i+1,j+1), 3 (i,j+1).
            let cv = [v(i, j), v(i + 1, j), v(i + 1, j + 1), v(i, j + 1)];
            if cv.iter().any(|c| c.is_nan()) {
                continue;
            }
            let cp = [
                (x[i], y[j]),
                (x[i + 1], y[j]),
                (x[i + 1], y[j + 1]),
                (x[i], y[j + 1]),
            ];
            let above: Vec<bool> = cv.iter().map(|&c| c >= level).collect();
            // Crossing point on edge k (between corner k and k+1).
            let cross = |k: usize| {
                let (a, b) = (k, (k + 1) % 4);
                let t = (level - cv[a]) / (cv[b] - cv[a]);
                (
                    cp[a].0 + t * (cp[b].0 - cp[a].0),
                    cp[a].1 + t * (cp[b].1 - cp[a].1),
                )
            };
            let crossed: Vec<usize> = (0..4).filter(|&k| above[k] != above[(k + 1) % 4]).collect();
            match crossed.len() {
                2 => segs.push((cross(crossed[0]), cross(crossed[1]))),
                4 => {
                    let centre = (cv[0] + cv[1] + cv[2] + cv[3]) / 4.0;
                    // If the centre is on the same side as corner 0, corner 0's region
                    // connects through the middle: pair edges (0,1) and (2,3); else (3,0),(1,2).
                    if (centre >= level) == above[0] {
                        segs.push((cross(0), cross(1)));
                        segs.push((cross(2), cross(3)));
                    } else {
                        segs.push((cross(3), cross(0)));
                        segs.push((cross(1), cross(2)));
                    }
                }
                _ => {}
            }
        }
    }
    segs
}

/// Geometry of a laid-out heat map (used for drawing and by the tests).
pub(crate) struct HeatLayout {
    pub fr: Frame,
    pub xa: Axis,
    pub ya: Axis,
    pub lo: f64,
    pub hi: f64,
    bar_ticks: Vec<(f64, String)>,
    tw: f64,
    bar_w: f64,
    ex: Vec<f64>,
    ey: Vec<f64>,
}

impl HeatLayout {
    /// Pixel position of data point (x, y).
    #[cfg_attr(not(test), allow(dead_code))]
    pub fn to_px(&self, x: f64, y: f64) -> (f64, f64) {
        (self.fr.px(self.xa.frac(x)), self.fr.py(self.ya.frac(y)))
    }
}

impl HeatMap {
    pub(crate) fn layout(&self, area: Rect) -> Result<HeatLayout, PlotError> {
        self.validate()?;
        let (lo, hi) = self.color_range()?;
        let ex = edges(&self.x);
        let ey = edges(&self.y);
        let xa = Axis {
            lo: ex[0],
            hi: ex[ex.len() - 1],
            scale: Scale::Linear,
        };
        let ya = Axis {
            lo: ey[0],
            hi: ey[ey.len() - 1],
            scale: Scale::Linear,
        };
        let sz = super::axis::Sizes::for_rect(&area);
        let bar_ticks = match self.colormap {
            ColorMap::Sequential => super::axis::linear_ticks(lo, hi, 6),
            ColorMap::Diverging => {
                // A step chosen from the larger side, so that 0 is always labelled.
                let step = super::axis::nice_step(hi.max(-lo), 3);
                super::axis::linear_ticks(lo, hi, ((hi - lo) / step).round() as usize)
            }
        };
        let tw = bar_ticks
            .iter()
            .map(|(_, s)| text::measure(s, sz.tick).0)
            .fold(0.0, f64::max);
        let bar_w = (sz.tick * 1.4).round();
        let lab_h = if self.value_label.is_empty() {
            0.0
        } else {
            text::line_height(sz.label) + sz.pad
        };
        let extra = 2.0 * sz.pad + bar_w + sz.tick_len + sz.pad / 2.0 + tw + sz.pad + lab_h;
        let fr = Frame::layout(
            area,
            &self.title,
            &self.x_label,
            &self.y_label,
            Ticks::numeric(xa, 6),
            Ticks::numeric(ya, 6),
            extra,
            false,
        );
        Ok(HeatLayout {
            fr,
            xa,
            ya,
            lo,
            hi,
            bar_ticks,
            tw,
            bar_w,
            ex,
            ey,
        })
    }
}

impl Figure for HeatMap {
    fn draw_into(&self, c: &mut Canvas, area: Rect) -> Result<(), PlotError> {
        let l = self.layout(area)?;
        let HeatLayout {
            fr,
            xa,
            ya,
            lo,
            hi,
            bar_ticks,
            tw,
            bar_w,
            ex,
            ey,
        } = l;
        let cm = self.colormap;
        let sz = fr.sizes;
        let p = fr.plot;
        let (nx, ny) = (self.x.len(), self.y.len());
        for j in 0..ny {
            let (ya0, ya1) = (fr.py(ya.frac(ey[j])), fr.py(ya.frac(ey[j + 1])));
            for i in 0..nx {
                let (xa0, xa1) = (fr.px(xa.frac(ex[i])), fr.px(xa.frac(ex[i + 1])));
                let v = self.values[j * nx + i];
                let col = if v.is_nan() {
                    Color::MISSING
                } else {
                    cm.at(norm(cm, lo, hi, v))
                };
                c.fill_rect_pixels(xa0, ya1, xa1, ya0, col, 1.0);
            }
        }
        if let Some(level) = self.contour {
            let segs = contour_segments(&self.x, &self.y, &self.values, level);
            let mut polys = Vec::new();
            for (a, b) in segs {
                let pa = (fr.px(xa.frac(a.0)), fr.py(ya.frac(a.1)));
                let pb = (fr.px(xa.frac(b.0)), fr.py(ya.frac(b.1)));
                polys.extend(stroke_polygons(&[pa, pb], sz.line));
            }
            c.fill_polygons(&polys, p, CONTOUR_COLOR, 1.0);
        }
        fr.draw_axes(c);
        // Colour bar.
        let bx0 = (p.x1 + 2.0 * sz.pad).round();
        let bar = Rect::new(bx0, p.y0, bx0 + bar_w, p.y1);
        let full = c.full_rect();
        let hpx = bar.height().round() as i64;
        for k in 0..hpx {
            let t = 1.0 - (k as f64 + 0.5) / hpx as f64;
            let col = cm.at(t);
            c.fill_rect_pixels(
                bar.x0,
                bar.y0 + k as f64,
                bar.x1,
                bar.y0 + k as f64 + 1.0,
                col,
                1.0,
            );
        }
        if let Some(level) = self.contour {
            if level >= lo && level <= hi {
                let y = bar.y1 - norm(cm, lo, hi, level) * bar.height();
                c.stroke(
                    &[(bar.x0, y), (bar.x1, y)],
                    sz.line,
                    full,
                    CONTOUR_COLOR,
                    1.0,
                );
            }
        }
        c.stroke_rect(
            Rect::new(bar.x0 - 0.5, bar.y0 - 0.5, bar.x1 + 0.5, bar.y1 + 0.5),
            1.0,
            Color::DARK,
        );
        for (v, s) in &bar_ticks {
            let f = norm(cm, lo, hi, *v);
            let y = (bar.y1 - f * bar.height()).round() + 0.5;
            c.stroke(
                &[(bar.x1, y), (bar.x1 + sz.tick_len, y)],
                1.0,
                full,
                Color::DARK,
                1.0,
            );
            text::draw_text(
                c,
                s,
                bar.x1 + sz.tick_len + sz.pad / 2.0,
                y,
                sz.tick,
                Color::DARK,
                HAlign::Left,
                VAlign::Center,
            );
        }
        if !self.value_label.is_empty() {
            let x = bar.x1
                + sz.tick_len
                + sz.pad / 2.0
                + tw
                + sz.pad
                + text::line_height(sz.label) / 2.0;
            text::draw_text_vertical(
                c,
                &self.value_label,
                x,
                (bar.y0 + bar.y1) / 2.0,
                sz.label,
                Color::BLACK,
            );
        }
        Ok(())
    }
}
