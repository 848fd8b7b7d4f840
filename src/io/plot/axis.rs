//! Axes: scales, tick generation and labelling, frame layout, grid and legend.

use super::canvas::{Canvas, Color, Rect};
use super::text::{self, HAlign, VAlign};

/// Scale of a value axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Scale {
    /// Linear axis.
    #[default]
    Linear,
    /// Base-10 logarithmic axis (see the module docs for the rule on non-positive values).
    Log10,
}

/// A numeric axis: maps data values to [0, 1].
#[derive(Clone, Copy, Debug)]
pub struct Axis {
    pub lo: f64,
    pub hi: f64,
    pub scale: Scale,
}

impl Axis {
    fn t(&self, v: f64) -> f64 {
        match self.scale {
            Scale::Linear => v,
            Scale::Log10 => v.log10(),
        }
    }
    /// Fraction of the axis at value `v` (0 at `lo`, 1 at `hi`). On a log axis,
    /// non-positive values map to -inf fraction (callers clip them to the bottom).
    pub fn frac(&self, v: f64) -> f64 {
        if self.scale == Scale::Log10 && v <= 0.0 {
            return -1e6;
        }
        let (a, b) = (self.t(self.lo), self.t(self.hi));
        (self.t(v) - a) / (b - a)
    }

    /// Builds an axis covering [lo, hi] with relative padding `pad` on both sides
    /// (in log space for log axes); degenerate ranges are widened.
    pub fn padded(lo: f64, hi: f64, pad: f64, scale: Scale) -> Axis {
        match scale {
            Scale::Linear => {
                let (mut lo, mut hi) = (lo, hi);
                if hi - lo <= f64::EPSILON * lo.abs().max(hi.abs()).max(1e-300) {
                    let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
                    lo -= d;
                    hi += d;
                }
                let d = (hi - lo) * pad;
                Axis {
                    lo: lo - d,
                    hi: hi + d,
                    scale,
                }
            }
            Scale::Log10 => {
                let (mut a, mut b) = (lo.log10(), hi.log10());
                if b - a < 1e-9 {
                    a -= 0.5;
                    b += 0.5;
                }
                let d = (b - a) * pad;
                Axis {
                    lo: 10f64.powf(a - d),
                    hi: 10f64.powf(b + d),
                    scale,
                }
            }
        }
    }

    /// Major ticks (value, label) and minor tick values, with about `target` labelled ticks.
    pub fn ticks(&self, target: usize) -> (Vec<(f64, String)>, Vec<f64>) {
        match self.scale {
            Scale::Linear => (linear_ticks(self.lo, self.hi, target), Vec::new()),
            Scale::Log10 => log_ticks(self.lo, self.hi, target),
        }
    }
}

/// "Nice" step (1, 2, 5 x 10^k) for about `target` intervals over `span`.
pub fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    let m = if norm <= 1.0 {
        1.0
    } else if norm <= 2.0 {
        2.0
    } else if norm <= 5.0 {
        5.0
    } else {
        10.0
    };
    m * mag
}

pub fn linear_ticks(lo: f64, hi: f64, target: usize) -> Vec<(f64, String)> {
    let step = nice_step(hi - lo, target);
    if !(step.is_finite() && step > 0.0) {
        return Vec::new();
    }
    let k0 = (lo / step - 1e-9).ceil() as i64;
    let k1 = (hi / step + 1e-9).floor() as i64;
    let vals: Vec<f64> = (k0..=k1).map(|k| k as f64 * step).collect();
    let maxabs = vals.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let sci = maxabs >= 1e5 || (step < 1e-3 && maxabs < 1e-2);
    vals.iter()
        .map(|&v| {
            let v = if v.abs() < step * 1e-6 { 0.0 } else { v };
            (v, format_linear(v, step, sci))
        })
        .collect()
}

fn format_linear(v: f64, step: f64, sci: bool) -> String {
    if sci {
        if v == 0.0 {
            return "0".to_string();
        }
        let e = v.abs().log10().floor() as i32;
        let mant = v / 10f64.powi(e);
        let sdig = (-(step / 10f64.powi(e)).log10().floor()).max(0.0) as usize;
        let m = format!("{:.*}", sdig, mant);
        if m == "1" {
            return format!("10^{{{}}}", e).replace('-', "−");
        }
        if m == "-1" {
            return format!("−10^{{{}}}", e).replace('-', "−");
        }
        return format!("{}×10^{{{}}}", m, e).replace('-', "−");
    }
    let dec = (-step.log10().floor()).max(0.0) as usize;
    let s = format!("{:.*}", dec, v);
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s.replace('-', "−")
    }
}

fn log_ticks(lo: f64, hi: f64, target: usize) -> (Vec<(f64, String)>, Vec<f64>) {
    let (a, b) = (lo.log10(), hi.log10());
    let k0 = a.floor() as i32;
    let k1 = b.ceil() as i32;
    let inside = |v: f64| v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9);
    let decades = (k0..=k1).filter(|&k| inside(10f64.powi(k))).count();
    let mults: &[f64] = if decades >= 2 {
        &[1.0]
    } else if b - a > 0.5 {
        &[1.0, 2.0, 5.0]
    } else {
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]
    };
    let every = decades.div_ceil(target.max(1)).max(1) as i32;
    let mut major = Vec::new();
    let mut minor = Vec::new();
    for k in k0..=k1 {
        for m in 1..10 {
            let v = m as f64 * 10f64.powi(k);
            if !inside(v) {
                continue;
            }
            let labelled = mults.contains(&(m as f64)) && (m != 1 || k.rem_euclid(every) == 0);
            if labelled {
                major.push((v, (m, k)));
            } else if decades < 12 || m == 1 {
                minor.push(v);
            }
        }
    }
    let plain = major.iter().all(|&(v, _)| (1e-3..=1e4).contains(&v));
    let labels = major
        .into_iter()
        .map(|(v, (m, k))| {
            let s = if plain {
                let dec = (-k).max(0) as usize;
                format!("{:.*}", dec, v)
            } else if m == 1 {
                format!("10^{{{}}}", k)
            } else {
                format!("{}×10^{{{}}}", m, k)
            };
            (v, s.replace('-', "−"))
        })
        .collect();
    (labels, minor)
}

/// Font sizes and paddings for a panel; `s` scales everything.
#[derive(Clone, Copy, Debug)]
pub struct Sizes {
    pub title: f64,
    pub label: f64,
    pub tick: f64,
    pub legend: f64,
    pub pad: f64,
    pub tick_len: f64,
    pub line: f64,
}

impl Sizes {
    pub fn for_rect(r: &Rect) -> Sizes {
        let s = (r.width() / 800.0)
            .min(r.height() / 600.0)
            .sqrt()
            .clamp(0.9, 2.0);
        Sizes {
            title: 18.0 * s,
            label: 15.0 * s,
            tick: 13.0 * s,
            legend: 13.0 * s,
            pad: 8.0 * s,
            tick_len: 5.0 * s,
            line: 2.0 * s,
        }
    }
}

/// Where the ticks of one axis go: numeric, or categorical with labels at given fractions.
pub enum Ticks {
    Numeric {
        axis: Axis,
        major: Vec<(f64, String)>,
        minor: Vec<f64>,
        target: usize,
    },
    Categorical(Vec<(f64, String)>),
}

impl Ticks {
    pub fn numeric(axis: Axis, target: usize) -> Ticks {
        let (major, minor) = axis.ticks(target);
        Ticks::Numeric {
            axis,
            major,
            minor,
            target,
        }
    }
    /// (fraction, label) of labelled ticks.
    fn labelled(&self) -> Vec<(f64, String)> {
        match self {
            Ticks::Numeric { axis, major, .. } => major
                .iter()
                .map(|(v, s)| (axis.frac(*v), s.clone()))
                .collect(),
            Ticks::Categorical(v) => v.clone(),
        }
    }
    fn minor_fracs(&self) -> Vec<f64> {
        match self {
            Ticks::Numeric { axis, minor, .. } => minor.iter().map(|v| axis.frac(*v)).collect(),
            Ticks::Categorical(_) => Vec::new(),
        }
    }
}

/// A laid-out frame: outer rectangle, plot area and the texts around it.
pub struct Frame {
    pub outer: Rect,
    pub plot: Rect,
    pub sizes: Sizes,
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub xt: Ticks,
    pub yt: Ticks,
    pub grid: bool,
}

impl Frame {
    #[allow(clippy::too_many_arguments)]
    /// Lays out the plot area inside `outer`, leaving `right_extra` pixels on the right
    /// (for a colour bar).
    pub fn layout(
        outer: Rect,
        title: &str,
        x_label: &str,
        y_label: &str,
        xt: Ticks,
        yt: Ticks,
        right_extra: f64,
        grid: bool,
    ) -> Frame {
        let sz = Sizes::for_rect(&outer);
        let tick_h = text::line_height(sz.tick);
        let top = sz.pad
            + if title.is_empty() {
                tick_h / 2.0
            } else {
                text::line_height(sz.title) + sz.pad
            };
        let bottom = sz.tick_len
            + sz.pad / 2.0
            + tick_h
            + if x_label.is_empty() {
                0.0
            } else {
                sz.pad / 2.0 + text::line_height(sz.label)
            }
            + sz.pad;
        let y0 = (outer.y0 + top).round();
        let y1 = (outer.y1 - bottom).round();
        // Thin out numeric y ticks so labels keep a gap (the height is known already).
        let yt = match yt {
            Ticks::Numeric { axis, target, .. } => {
                let mut target = target;
                loop {
                    let t = Ticks::numeric(axis, target);
                    if t.labelled().len() as f64 * 2.6 * tick_h <= y1 - y0 || target <= 2 {
                        break t;
                    }
                    target -= 1;
                }
            }
            t => t,
        };
        let ytw = yt
            .labelled()
            .iter()
            .map(|(_, s)| text::measure(s, sz.tick).0)
            .fold(0.0, f64::max);
        let left = sz.pad
            + if y_label.is_empty() {
                0.0
            } else {
                text::line_height(sz.label) + sz.pad
            }
            + ytw
            + sz.pad / 2.0
            + sz.tick_len;
        let x0 = (outer.x0 + left).round();
        // Right margin: room for half of the last x label, which depends on the ticks,
        // which depend on the width: iterate a few times.
        let right_for = |t: &Ticks| {
            let last_w = t
                .labelled()
                .iter()
                .filter(|(f, _)| *f > 0.8)
                .map(|(_, s)| text::measure(s, sz.tick).0 / 2.0)
                .fold(0.0, f64::max);
            (sz.pad * 2.0).max(last_w + sz.pad / 2.0) + right_extra
        };
        let mut xt = xt;
        let mut x1 = (outer.x1 - right_for(&xt)).round();
        for _ in 0..3 {
            if let Ticks::Numeric { axis, target, .. } = xt {
                let mut target = target;
                xt = loop {
                    let t = Ticks::numeric(axis, target);
                    let need: f64 = t
                        .labelled()
                        .iter()
                        .map(|(_, s)| text::measure(s, sz.tick).0 + 1.5 * sz.tick)
                        .sum();
                    if need <= x1 - x0 || target <= 2 {
                        break t;
                    }
                    target -= 1;
                };
            }
            let nx1 = (outer.x1 - right_for(&xt)).round();
            if nx1 >= x1 {
                break;
            }
            x1 = nx1;
        }
        let plot = Rect::new(x0, y0, x1, y1);
        Frame {
            outer,
            plot,
            sizes: sz,
            title: title.to_string(),
            x_label: x_label.to_string(),
            y_label: y_label.to_string(),
            xt,
            yt,
            grid,
        }
    }

    /// Pixel x of fraction f along x.
    pub fn px(&self, f: f64) -> f64 {
        self.plot.x0 + f * self.plot.width()
    }
    /// Pixel y of fraction f along y (f = 0 at the bottom).
    pub fn py(&self, f: f64) -> f64 {
        self.plot.y1 - f * self.plot.height()
    }

    /// Light grid lines at the major ticks (draw before the data).
    pub fn draw_grid(&self, c: &mut Canvas) {
        if !self.grid {
            return;
        }
        let p = self.plot;
        for (f, _) in self.xt.labelled() {
            if (0.0..=1.0).contains(&f) {
                let x = self.px(f).round() + 0.5;
                c.stroke(&[(x, p.y0), (x, p.y1)], 1.0, p, Color::GRID, 1.0);
            }
        }
        for (f, _) in self.yt.labelled() {
            if (0.0..=1.0).contains(&f) {
                let y = self.py(f).round() + 0.5;
                c.stroke(&[(p.x0, y), (p.x1, y)], 1.0, p, Color::GRID, 1.0);
            }
        }
    }

    /// Frame box, ticks, tick labels, axis labels and title (draw after the data).
    pub fn draw_axes(&self, c: &mut Canvas) {
        let sz = self.sizes;
        let p = self.plot;
        let full = c.full_rect();
        let box_r = Rect::new(p.x0 - 0.5, p.y0 - 0.5, p.x1 + 0.5, p.y1 + 0.5);
        c.stroke_rect(box_r, 1.0, Color::DARK);
        let tl = sz.tick_len;
        for f in self.xt.minor_fracs() {
            if (0.0..=1.0).contains(&f) {
                let x = self.px(f).round() + 0.5;
                c.stroke(
                    &[(x, p.y1), (x, p.y1 + tl * 0.6)],
                    1.0,
                    full,
                    Color::DARK,
                    1.0,
                );
            }
        }
        for f in self.yt.minor_fracs() {
            if (0.0..=1.0).contains(&f) {
                let y = self.py(f).round() + 0.5;
                c.stroke(
                    &[(p.x0 - tl * 0.6, y), (p.x0, y)],
                    1.0,
                    full,
                    Color::DARK,
                    1.0,
                );
            }
        }
        for (f, s) in self.xt.labelled() {
            if (-1e-9..=1.0 + 1e-9).contains(&f) {
                let x = self.px(f).round() + 0.5;
                c.stroke(&[(x, p.y1), (x, p.y1 + tl)], 1.0, full, Color::DARK, 1.0);
                text::draw_text(
                    c,
                    &s,
                    x,
                    p.y1 + tl + sz.pad / 2.0,
                    sz.tick,
                    Color::DARK,
                    HAlign::Center,
                    VAlign::Top,
                );
            }
        }
        for (f, s) in self.yt.labelled() {
            if (-1e-9..=1.0 + 1e-9).contains(&f) {
                let y = self.py(f).round() + 0.5;
                c.stroke(&[(p.x0 - tl, y), (p.x0, y)], 1.0, full, Color::DARK, 1.0);
                text::draw_text(
                    c,
                    &s,
                    p.x0 - tl - sz.pad / 2.0,
                    y,
                    sz.tick,
                    Color::DARK,
                    HAlign::Right,
                    VAlign::Center,
                );
            }
        }
        if !self.x_label.is_empty() {
            text::draw_text(
                c,
                &self.x_label,
                (p.x0 + p.x1) / 2.0,
                self.outer.y1 - sz.pad,
                sz.label,
                Color::BLACK,
                HAlign::Center,
                VAlign::Bottom,
            );
        }
        if !self.y_label.is_empty() {
            let lh = text::line_height(sz.label);
            text::draw_text_vertical(
                c,
                &self.y_label,
                self.outer.x0 + sz.pad + lh / 2.0,
                (p.y0 + p.y1) / 2.0,
                sz.label,
                Color::BLACK,
            );
        }
        if !self.title.is_empty() {
            text::draw_text(
                c,
                &self.title,
                (self.outer.x0 + self.outer.x1) / 2.0,
                self.outer.y0 + sz.pad,
                sz.title,
                Color::BLACK,
                HAlign::Center,
                VAlign::Top,
            );
        }
    }
}

/// How a legend entry is drawn.
#[derive(Clone, Copy, Debug)]
pub enum Swatch {
    /// A line, optionally over a shaded band (colour, alpha).
    Line {
        color: Color,
        band: Option<(Color, f32)>,
    },
    /// A filled patch with alpha and an opaque outline.
    Patch { color: Color, alpha: f32 },
    /// A marker with an error bar.
    Marker { color: Color },
}

/// Draws a legend inside the plot area, in the corner where it hides the fewest
/// of the given data pixels.
pub fn draw_legend(
    c: &mut Canvas,
    fr: &Frame,
    entries: &[(String, Swatch)],
    data_px: &[(f64, f64)],
) {
    if entries.is_empty() {
        return;
    }
    let sz = fr.sizes;
    let lh = text::line_height(sz.legend) * 1.35;
    let sw = 2.2 * sz.legend;
    let tw = entries
        .iter()
        .map(|(s, _)| text::measure(s, sz.legend).0)
        .fold(0.0, f64::max);
    let w = (sz.pad + sw + sz.pad + tw + sz.pad).ceil();
    let h = (sz.pad + lh * entries.len() as f64 + sz.pad / 2.0).ceil();
    let p = fr.plot;
    let m = sz.pad;
    let corners = [
        Rect::new(p.x1 - m - w, p.y0 + m, p.x1 - m, p.y0 + m + h),
        Rect::new(p.x0 + m, p.y0 + m, p.x0 + m + w, p.y0 + m + h),
        Rect::new(p.x1 - m - w, p.y1 - m - h, p.x1 - m, p.y1 - m),
        Rect::new(p.x0 + m, p.y1 - m - h, p.x0 + m + w, p.y1 - m),
    ];
    let mut best = corners[0];
    let mut best_n = usize::MAX;
    for r in corners {
        let n = data_px.iter().filter(|(x, y)| r.contains(*x, *y)).count();
        if n < best_n {
            best_n = n;
            best = r;
        }
    }
    let r = Rect::new(
        best.x0.round() + 0.5,
        best.y0.round() + 0.5,
        best.x1.round() + 0.5,
        best.y1.round() + 0.5,
    );
    let full = c.full_rect();
    c.fill_rect(r, full, Color::WHITE, 0.9);
    c.stroke_rect(r, 1.0, Color(160, 160, 160));
    for (i, (name, swatch)) in entries.iter().enumerate() {
        let cy = r.y0 + sz.pad / 2.0 + lh * (i as f64 + 0.5);
        let x0 = r.x0 + sz.pad;
        match *swatch {
            Swatch::Line { color, band } => {
                if let Some((bc, ba)) = band {
                    c.fill_rect(
                        Rect::new(x0, cy - lh * 0.3, x0 + sw, cy + lh * 0.3),
                        full,
                        bc,
                        ba,
                    );
                }
                c.stroke(&[(x0, cy), (x0 + sw, cy)], sz.line, full, color, 1.0);
            }
            Swatch::Patch { color, alpha } => {
                let pr = Rect::new(x0, cy - lh * 0.3, x0 + sw, cy + lh * 0.3);
                c.fill_rect(pr, full, color, alpha);
                c.stroke(
                    &[
                        (pr.x0, pr.y0),
                        (pr.x1, pr.y0),
                        (pr.x1, pr.y1),
                        (pr.x0, pr.y1),
                        (pr.x0, pr.y0),
                    ],
                    1.2,
                    full,
                    color,
                    1.0,
                );
            }
            Swatch::Marker { color } => {
                let xm = x0 + sw / 2.0;
                c.stroke(
                    &[(xm, cy - lh * 0.35), (xm, cy + lh * 0.35)],
                    sz.line * 0.75,
                    full,
                    color,
                    1.0,
                );
                c.fill_circle(xm, cy, sz.line * 2.0, full, color, 1.0);
            }
        }
        text::draw_text(
            c,
            name,
            x0 + sw + sz.pad,
            cy,
            sz.legend,
            Color::DARK,
            HAlign::Left,
            VAlign::Center,
        );
    }
}
