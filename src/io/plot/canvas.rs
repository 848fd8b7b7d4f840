//! RGB raster canvas with anti-aliased polygon filling (via `ab_glyph_rasterizer`),
//! strokes, PNG encoding and atomic file writing.

use super::PlotError;
use ab_glyph_rasterizer::{point, Rasterizer};
use std::io::Write;
use std::path::Path;

/// An opaque RGB colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Color(pub u8, pub u8, pub u8);

impl Color {
    pub const WHITE: Color = Color(255, 255, 255);
    pub const BLACK: Color = Color(0, 0, 0);
    pub const DARK: Color = Color(30, 30, 30);
    pub const GRID: Color = Color(225, 225, 225);
    pub const MISSING: Color = Color(200, 200, 200);

    /// Linear interpolation between two colours, `t` in [0, 1].
    pub fn lerp(self, other: Color, t: f64) -> Color {
        let t = t.clamp(0.0, 1.0);
        let f = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * t).round() as u8;
        Color(f(self.0, other.0), f(self.1, other.1), f(self.2, other.2))
    }
}

/// Axis-aligned rectangle in pixel coordinates (x to the right, y down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
}

impl Rect {
    pub fn new(x0: f64, y0: f64, x1: f64, y1: f64) -> Rect {
        Rect { x0, y0, x1, y1 }
    }
    pub fn width(&self) -> f64 {
        self.x1 - self.x0
    }
    pub fn height(&self) -> f64 {
        self.y1 - self.y0
    }
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.x0 && x <= self.x1 && y >= self.y0 && y <= self.y1
    }
    pub fn intersects(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
}

/// 8-bit RGB image, row-major, top row first.
pub struct Canvas {
    pub width: u32,
    pub height: u32,
    pub data: Vec<u8>,
}

impl Canvas {
    pub fn new(width: u32, height: u32, bg: Color) -> Canvas {
        let n = width as usize * height as usize;
        let mut data = Vec::with_capacity(n * 3);
        for _ in 0..n {
            data.extend_from_slice(&[bg.0, bg.1, bg.2]);
        }
        Canvas {
            width,
            height,
            data,
        }
    }

    pub fn full_rect(&self) -> Rect {
        Rect::new(0.0, 0.0, self.width as f64, self.height as f64)
    }

    /// RGB value of pixel (x, y); `None` outside the image.
    pub fn pixel(&self, x: i64, y: i64) -> Option<Color> {
        if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 {
            return None;
        }
        let i = (y as usize * self.width as usize + x as usize) * 3;
        Some(Color(self.data[i], self.data[i + 1], self.data[i + 2]))
    }

    /// Blends `c` with coverage `a` (0..1) onto pixel (x, y).
    pub fn blend(&mut self, x: i64, y: i64, c: Color, a: f32) {
        if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 || a <= 0.0 {
            return;
        }
        let a = a.min(1.0);
        let i = (y as usize * self.width as usize + x as usize) * 3;
        let mix = |d: u8, s: u8| -> u8 { (d as f32 * (1.0 - a) + s as f32 * a).round() as u8 };
        self.data[i] = mix(self.data[i], c.0);
        self.data[i + 1] = mix(self.data[i + 1], c.1);
        self.data[i + 2] = mix(self.data[i + 2], c.2);
    }

    /// Fills the pixels whose centres lie in [x0, x1) x [y0, y1) (no anti-aliasing;
    /// used for heat-map cells so that adjacent cells tile without seams).
    pub fn fill_rect_pixels(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: Color, alpha: f32) {
        let xa = x0.round().max(0.0) as i64;
        let xb = (x1.round() as i64).min(self.width as i64);
        let ya = y0.round().max(0.0) as i64;
        let yb = (y1.round() as i64).min(self.height as i64);
        for y in ya..yb {
            for x in xa..xb {
                self.blend(x, y, c, alpha);
            }
        }
    }

    /// Anti-aliased fill of a union of polygons, clipped to `clip`. All polygons are
    /// accumulated into one coverage mask (so overlaps do not darken), then blended once.
    pub fn fill_polygons(&mut self, polys: &[Vec<(f64, f64)>], clip: Rect, c: Color, alpha: f32) {
        let clip = Rect::new(
            clip.x0.max(0.0),
            clip.y0.max(0.0),
            clip.x1.min(self.width as f64),
            clip.y1.min(self.height as f64),
        );
        // Bounding box of everything, intersected with the clip rectangle.
        let (mut bx0, mut by0, mut bx1, mut by1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for p in polys.iter().flatten() {
            bx0 = bx0.min(p.0);
            by0 = by0.min(p.1);
            bx1 = bx1.max(p.0);
            by1 = by1.max(p.1);
        }
        bx0 = bx0.max(clip.x0).floor();
        by0 = by0.max(clip.y0).floor();
        bx1 = bx1.min(clip.x1).ceil();
        by1 = by1.min(clip.y1).ceil();
        if !(bx1 > bx0 && by1 > by0) {
            return;
        }
        let w = (bx1 - bx0) as usize;
        let h = (by1 - by0) as usize;
        let mut r = Rasterizer::new(w + 2, h + 1);
        let box_clip = Rect::new(bx0, by0, bx1, by1);
        for poly in polys {
            let mut pts = clip_polygon(poly, &box_clip);
            if pts.len() < 3 {
                continue;
            }
            // Consistent orientation so that overlapping pieces add up instead of cancelling.
            if signed_area(&pts) < 0.0 {
                pts.reverse();
            }
            for k in 0..pts.len() {
                let a = pts[k];
                let b = pts[(k + 1) % pts.len()];
                r.draw_line(
                    point((a.0 - bx0) as f32, (a.1 - by0) as f32),
                    point((b.0 - bx0) as f32, (b.1 - by0) as f32),
                );
            }
        }
        let mut cov = Vec::with_capacity((w + 2) * (h + 1));
        r.for_each_pixel(|_, v| cov.push(v));
        for y in 0..h {
            for x in 0..w {
                let v = cov[y * (w + 2) + x];
                if v > 0.0 {
                    self.blend(
                        bx0 as i64 + x as i64,
                        by0 as i64 + y as i64,
                        c,
                        v.min(1.0) * alpha,
                    );
                }
            }
        }
    }

    pub fn fill_polygon(&mut self, poly: &[(f64, f64)], clip: Rect, c: Color, alpha: f32) {
        self.fill_polygons(&[poly.to_vec()], clip, c, alpha);
    }

    /// Anti-aliased axis-aligned rectangle.
    pub fn fill_rect(&mut self, r: Rect, clip: Rect, c: Color, alpha: f32) {
        let p = vec![(r.x0, r.y0), (r.x1, r.y0), (r.x1, r.y1), (r.x0, r.y1)];
        self.fill_polygon(&p, clip, c, alpha);
    }

    /// Stroke of a polyline with round joins and caps, `width` in pixels.
    pub fn stroke(&mut self, pts: &[(f64, f64)], width: f64, clip: Rect, c: Color, alpha: f32) {
        let polys = stroke_polygons(pts, width);
        self.fill_polygons(&polys, clip, c, alpha);
    }

    /// Filled disc.
    pub fn fill_circle(&mut self, cx: f64, cy: f64, r: f64, clip: Rect, c: Color, alpha: f32) {
        self.fill_polygon(&circle(cx, cy, r), clip, c, alpha);
    }

    /// Rectangle outline (crisp for integer-plus-half coordinates and width 1).
    pub fn stroke_rect(&mut self, r: Rect, width: f64, c: Color) {
        let pts = [
            (r.x0, r.y0),
            (r.x1, r.y0),
            (r.x1, r.y1),
            (r.x0, r.y1),
            (r.x0, r.y0),
        ];
        let full = self.full_rect();
        let polys: Vec<Vec<(f64, f64)>> = pts
            .windows(2)
            .map(|s| segment_box(s[0], s[1], width))
            .collect();
        self.fill_polygons(&polys, full, c, 1.0);
    }

    /// Encodes the canvas as an 8-bit RGB PNG.
    pub fn encode_png(&self) -> Result<Vec<u8>, PlotError> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width, self.height);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            enc.set_compression(png::Compression::Balanced);
            let mut w = enc
                .write_header()
                .map_err(|e| PlotError::Encode(e.to_string()))?;
            w.write_image_data(&self.data)
                .map_err(|e| PlotError::Encode(e.to_string()))?;
            w.finish().map_err(|e| PlotError::Encode(e.to_string()))?;
        }
        Ok(out)
    }
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, then a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), PlotError> {
    let io_err = |source: std::io::Error| PlotError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file_name = path.file_name().ok_or_else(|| {
        io_err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "path has no file name",
        ))
    })?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(file_name);
    tmp_name.push(format!(".tmp{}", std::process::id()));
    let tmp = dir.join(tmp_name);
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(io_err(e));
    }
    Ok(())
}

fn signed_area(p: &[(f64, f64)]) -> f64 {
    let mut a = 0.0;
    for k in 0..p.len() {
        let (x0, y0) = p[k];
        let (x1, y1) = p[(k + 1) % p.len()];
        a += x0 * y1 - x1 * y0;
    }
    0.5 * a
}

/// Sutherland–Hodgman clipping of a polygon against an axis-aligned rectangle.
fn clip_polygon(poly: &[(f64, f64)], r: &Rect) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = poly.to_vec();
    // (axis, bound, keep_if_greater)
    let planes = [
        (0, r.x0, true),
        (0, r.x1, false),
        (1, r.y0, true),
        (1, r.y1, false),
    ];
    for &(axis, bound, greater) in &planes {
        if out.is_empty() {
            break;
        }
        let inside = |p: &(f64, f64)| {
            let v = if axis == 0 { p.0 } else { p.1 };
            if greater {
                v >= bound
            } else {
                v <= bound
            }
        };
        let input = std::mem::take(&mut out);
        for k in 0..input.len() {
            let cur = input[k];
            let prev = input[(k + input.len() - 1) % input.len()];
            let (ci, pi) = (inside(&cur), inside(&prev));
            if ci != pi {
                let (a0, a1) = if axis == 0 {
                    (prev.0, cur.0)
                } else {
                    (prev.1, cur.1)
                };
                let t = (bound - a0) / (a1 - a0);
                out.push((prev.0 + (cur.0 - prev.0) * t, prev.1 + (cur.1 - prev.1) * t));
            }
            if ci {
                out.push(cur);
            }
        }
    }
    out
}

/// Polygon approximating a circle.
pub fn circle(cx: f64, cy: f64, r: f64) -> Vec<(f64, f64)> {
    let n = ((r * 4.0).ceil() as usize).clamp(8, 64);
    (0..n)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / n as f64;
            (cx + r * t.cos(), cy + r * t.sin())
        })
        .collect()
}

/// Rectangle covering the segment a-b with the given width (butt caps).
fn segment_box(a: (f64, f64), b: (f64, f64), width: f64) -> Vec<(f64, f64)> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len = (dx * dx + dy * dy).sqrt();
    let h = width / 2.0;
    let (ux, uy) = if len > 0.0 {
        (dx / len, dy / len)
    } else {
        (1.0, 0.0)
    };
    // Extend by half a width along the segment so that corners of rectangles close.
    let (ax, ay) = (a.0 - ux * h, a.1 - uy * h);
    let (bx, by) = (b.0 + ux * h, b.1 + uy * h);
    let (nx, ny) = (-uy * h, ux * h);
    vec![
        (ax + nx, ay + ny),
        (bx + nx, by + ny),
        (bx - nx, by - ny),
        (ax - nx, ay - ny),
    ]
}

pub fn stroke_polygons(pts: &[(f64, f64)], width: f64) -> Vec<Vec<(f64, f64)>> {
    let h = width / 2.0;
    let mut polys = Vec::new();
    for s in pts.windows(2) {
        let (a, b) = (s[0], s[1]);
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = (dx * dx + dy * dy).sqrt();
        if len <= 1e-9 {
            continue;
        }
        let (nx, ny) = (-dy / len * h, dx / len * h);
        polys.push(vec![
            (a.0 + nx, a.1 + ny),
            (b.0 + nx, b.1 + ny),
            (b.0 - nx, b.1 - ny),
            (a.0 - nx, a.1 - ny),
        ]);
    }
    if width > 1.2 {
        for p in pts {
            polys.push(circle(p.0, p.1, h));
        }
    }
    polys
}
