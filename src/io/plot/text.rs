//! Text rendering with the embedded DejaVu Sans font (no system fonts are used).
//!
//! Labels accept a tiny markup: `^{...}` renders a superscript and `_{...}` a subscript,
//! e.g. `"area (µm^{2})"` or `"F_{int}"`. Everything else is drawn literally.

use super::canvas::{Canvas, Color};
use ab_glyph::{point, Font, FontRef, PxScale, ScaleFont};
use std::sync::OnceLock;

static FONT_BYTES: &[u8] = include_bytes!("DejaVuSans.ttf");
static FONT: OnceLock<Option<FontRef<'static>>> = OnceLock::new();

fn font() -> Option<&'static FontRef<'static>> {
    FONT.get_or_init(|| FontRef::try_from_slice(FONT_BYTES).ok())
        .as_ref()
}

#[derive(Clone, Copy, PartialEq, Debug)]
pub enum HAlign {
    Left,
    Center,
    Right,
}

#[derive(Clone, Copy, PartialEq, Debug)]
pub enum VAlign {
    Top,
    Center,
    Bottom,
}

#[derive(Clone, Copy, PartialEq)]
enum Shift {
    Normal,
    Sup,
    Sub,
}

/// Splits the markup into (text, shift) runs.
fn parse(text: &str) -> Vec<(String, Shift)> {
    let mut runs = Vec::new();
    let mut cur = String::new();
    let chars: Vec<char> = text.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if (c == '^' || c == '_') && i + 1 < chars.len() && chars[i + 1] == '{' {
            if let Some(end) = chars[i + 2..].iter().position(|&d| d == '}') {
                if !cur.is_empty() {
                    runs.push((std::mem::take(&mut cur), Shift::Normal));
                }
                let inner: String = chars[i + 2..i + 2 + end].iter().collect();
                runs.push((inner, if c == '^' { Shift::Sup } else { Shift::Sub }));
                i += end + 3;
                continue;
            }
        }
        cur.push(c);
        i += 1;
    }
    if !cur.is_empty() {
        runs.push((cur, Shift::Normal));
    }
    runs
}

/// A laid-out line of text: coverage mask with the baseline at row `ascent`.
struct Mask {
    w: usize,
    h: usize,
    ascent: usize,
    a: Vec<f32>,
}

/// Width, ascent and descent (positive, below the baseline) in pixels.
pub fn measure(text: &str, size: f64) -> (f64, f64, f64) {
    let Some(f) = font() else {
        return (0.0, 0.0, 0.0);
    };
    let sf = f.as_scaled(PxScale::from(size as f32));
    let (asc, desc) = (sf.ascent() as f64, -sf.descent() as f64);
    (advance_width(text, size), asc, desc)
}

fn run_size(size: f64, s: Shift) -> f64 {
    if s == Shift::Normal {
        size
    } else {
        size * 0.7
    }
}

fn advance_width(text: &str, size: f64) -> f64 {
    let Some(f) = font() else {
        return 0.0;
    };
    let mut x = 0.0f64;
    for (run, shift) in parse(text) {
        let sf = f.as_scaled(PxScale::from(run_size(size, shift) as f32));
        let mut prev = None;
        for c in run.chars() {
            let g = sf.glyph_id(c);
            if let Some(p) = prev {
                x += sf.kern(p, g) as f64;
            }
            x += sf.h_advance(g) as f64;
            prev = Some(g);
        }
    }
    x
}

fn layout(text: &str, size: f64) -> Mask {
    let (w, asc, desc) = measure(text, size);
    // Room for superscripts above and subscripts below.
    let ascent = (asc + 0.25 * size).ceil() as usize;
    let h = ascent + (desc + 0.25 * size).ceil() as usize;
    let w = w.ceil() as usize + 2;
    let mut m = Mask {
        w,
        h,
        ascent,
        a: vec![0.0; w * h],
    };
    let Some(f) = font() else {
        return m;
    };
    let mut x = 0.0f32;
    for (run, shift) in parse(text) {
        let rs = run_size(size, shift) as f32;
        let dy = match shift {
            Shift::Normal => 0.0,
            Shift::Sup => -0.38 * size as f32,
            Shift::Sub => 0.18 * size as f32,
        };
        let sf = f.as_scaled(PxScale::from(rs));
        let mut prev = None;
        for c in run.chars() {
            let gid = sf.glyph_id(c);
            if let Some(p) = prev {
                x += sf.kern(p, gid);
            }
            let glyph = gid.with_scale_and_position(rs, point(x, ascent as f32 + dy));
            if let Some(og) = f.outline_glyph(glyph) {
                let b = og.px_bounds();
                og.draw(|gx, gy, cov| {
                    let px = b.min.x as i64 + gx as i64;
                    let py = b.min.y as i64 + gy as i64;
                    if px >= 0 && py >= 0 && (px as usize) < m.w && (py as usize) < m.h {
                        let i = py as usize * m.w + px as usize;
                        m.a[i] = (m.a[i] + cov).min(1.0);
                    }
                });
            }
            x += sf.h_advance(gid);
            prev = Some(gid);
        }
    }
    m
}

#[allow(clippy::too_many_arguments)]
/// Draws horizontal text anchored at (x, y). Vertical alignment refers to the
/// ascent/descent box of the main font size.
pub fn draw_text(
    c: &mut Canvas,
    text: &str,
    x: f64,
    y: f64,
    size: f64,
    color: Color,
    ha: HAlign,
    va: VAlign,
) {
    if text.is_empty() {
        return;
    }
    let (w, asc, desc) = measure(text, size);
    let m = layout(text, size);
    let left = match ha {
        HAlign::Left => x,
        HAlign::Center => x - w / 2.0,
        HAlign::Right => x - w,
    };
    let baseline = match va {
        VAlign::Top => y + asc,
        VAlign::Center => y + (asc - desc) / 2.0,
        VAlign::Bottom => y - desc,
    };
    let ox = left.round() as i64;
    let oy = baseline.round() as i64 - m.ascent as i64;
    for my in 0..m.h {
        for mx in 0..m.w {
            let a = m.a[my * m.w + mx];
            if a > 0.0 {
                c.blend(ox + mx as i64, oy + my as i64, color, a);
            }
        }
    }
}

/// Draws text rotated by 90° counter-clockwise (reading upwards), centred at (cx, cy).
pub fn draw_text_vertical(c: &mut Canvas, text: &str, cx: f64, cy: f64, size: f64, color: Color) {
    if text.is_empty() {
        return;
    }
    let (w, asc, desc) = measure(text, size);
    let m = layout(text, size);
    // In the unrotated mask the text box is columns [0, w), rows [ascent-asc, ascent+desc).
    // Rotating CCW: mask (mx, my) -> canvas (ox + my, oy - mx).
    let box_top = m.ascent as f64 - asc;
    let ox = (cx - (asc + desc) / 2.0 - box_top).round() as i64;
    let oy = (cy + w / 2.0).round() as i64;
    for my in 0..m.h {
        for mx in 0..m.w {
            let a = m.a[my * m.w + mx];
            if a > 0.0 {
                c.blend(ox + my as i64, oy - mx as i64, color, a);
            }
        }
    }
}

/// Height of a text line (ascent + descent) at this size.
pub fn line_height(size: f64) -> f64 {
    let (_, a, d) = measure("Ag", size);
    a + d
}

/// True when the embedded font parsed (it always should).
pub fn font_ok() -> bool {
    font().is_some()
}
