//! Tests: rendering (decoded back from PNG), colours where expected, error paths,
//! determinism, atomic writes.

use super::histogram::HIST_ALPHA;
use super::line::BAND_ALPHA;
use super::*;
use std::path::PathBuf;

fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut r = dec.read_info().expect("png header");
    let mut buf = vec![0; r.output_buffer_size().expect("png buffer size")];
    let info = r.next_frame(&mut buf).expect("png frame");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

struct Img {
    w: u32,
    h: u32,
    d: Vec<u8>,
}

impl Img {
    fn from_png(bytes: &[u8]) -> Img {
        let (w, h, d) = decode(bytes);
        Img { w, h, d }
    }
    fn px(&self, x: i64, y: i64) -> Color {
        let i = (y as usize * self.w as usize + x as usize) * 3;
        Color(self.d[i], self.d[i + 1], self.d[i + 2])
    }
    fn count(&self, c: Color, tol: i32) -> usize {
        self.d
            .chunks(3)
            .filter(|p| close(Color(p[0], p[1], p[2]), c, tol))
            .count()
    }
    /// Is there a pixel within `r` of (x, y) close to colour `c`?
    fn near(&self, x: f64, y: f64, r: i64, c: Color, tol: i32) -> bool {
        let (x, y) = (x.round() as i64, y.round() as i64);
        for dy in -r..=r {
            for dx in -r..=r {
                let (a, b) = (x + dx, y + dy);
                if a >= 0
                    && b >= 0
                    && a < self.w as i64
                    && b < self.h as i64
                    && close(self.px(a, b), c, tol)
                {
                    return true;
                }
            }
        }
        false
    }
    /// Number of dark (text-like) pixels in a rectangle.
    fn dark_in(&self, x0: u32, y0: u32, x1: u32, y1: u32) -> usize {
        let mut n = 0;
        for y in y0..y1.min(self.h) {
            for x in x0..x1.min(self.w) {
                let c = self.px(x as i64, y as i64);
                if (c.0 as u32 + c.1 as u32 + c.2 as u32) < 200 {
                    n += 1;
                }
            }
        }
        n
    }
}

fn close(a: Color, b: Color, tol: i32) -> bool {
    (a.0 as i32 - b.0 as i32).abs() <= tol
        && (a.1 as i32 - b.1 as i32).abs() <= tol
        && (a.2 as i32 - b.2 as i32).abs() <= tol
}

/// Colour `c` blended with alpha `a` over white, as the canvas computes it.
fn over_white(c: Color, a: f32) -> Color {
    let m = |s: u8| (255.0 * (1.0 - a) + s as f32 * a).round() as u8;
    Color(m(c.0), m(c.1), m(c.2))
}

fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "epithelium_plot_test_{}_{}",
        std::process::id(),
        name
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn line_plot() -> LinePlot {
    let x: Vec<f64> = (0..=40).map(|k| k as f64 / 4.0).collect();
    let y: Vec<f64> = x.iter().map(|_| 1.0).collect();
    let lo = x.iter().map(|_| 0.5).collect();
    let hi = x.iter().map(|_| 1.5).collect();
    let y2: Vec<f64> = x.iter().map(|&t| 2.0 + 0.1 * t).collect();
    LinePlot::new("Curvature", "time", "H")
        .series(Series::new("band", x.clone(), y).with_band(lo, hi))
        .series(Series::new("plain", x, y2))
}

fn parabola_map() -> HeatMap {
    // f(x, y) = y - x^2 on [-1, 1] x [0, 1]: zero line y = x^2.
    let n = 51;
    let x: Vec<f64> = (0..n)
        .map(|i| -1.0 + 2.0 * i as f64 / (n - 1) as f64)
        .collect();
    let y: Vec<f64> = (0..n).map(|j| j as f64 / (n - 1) as f64).collect();
    let mut v = Vec::new();
    for &yy in &y {
        for &xx in &x {
            v.push(yy - xx * xx);
        }
    }
    HeatMap::new(x, y, v).labels("f = y − x^{2}", "x", "y", "f")
}

fn interval_plot() -> IntervalPlot {
    IntervalPlot::new(
        "Speed",
        "region",
        "speed",
        &["proliferative", "migratory", "death"],
    )
    .group(IntervalGroup::new(
        "fixed",
        vec![1.0, 2.0, 1.5],
        vec![0.8, 1.7, 1.2],
        vec![1.2, 2.3, 1.8],
    ))
    .group(IntervalGroup::new(
        "deformable",
        vec![1.2, 2.4, 1.1],
        vec![1.0, 2.0, 0.9],
        vec![1.4, 2.8, 1.3],
    ))
}

fn histogram() -> Histogram {
    let a: Vec<f64> = (0..200).map(|k| 10.0 + (k % 20) as f64 * 0.5).collect();
    let b: Vec<f64> = (0..150).map(|k| 14.0 + (k % 15) as f64 * 0.6).collect();
    Histogram::new("Migration time", "time (h)", "count", 20)
        .group(HistGroup::new("fixed", a))
        .group(HistGroup::new("deformable", b))
}

#[test]
fn line_plot_size_band_and_line_colours() {
    let img = Img::from_png(&line_plot().png_bytes(800, 600).unwrap());
    assert_eq!((img.w, img.h), (800, 600));
    let band = over_white(series_color(0), BAND_ALPHA);
    assert!(img.count(band, 2) > 5000, "band colour missing");
    assert!(img.count(series_color(0), 10) > 300, "line colour missing");
    assert!(
        img.count(series_color(1), 10) > 300,
        "second series colour missing"
    );
    // In the middle column the band lies both above and below the line.
    let x = 400;
    let ys_line: Vec<i64> = (0..600)
        .filter(|&y| close(img.px(x, y), series_color(0), 10))
        .collect();
    let ys_band: Vec<i64> = (0..600).filter(|&y| close(img.px(x, y), band, 2)).collect();
    assert!(!ys_line.is_empty() && !ys_band.is_empty());
    let yl = ys_line[ys_line.len() / 2];
    assert!(ys_band.iter().any(|&y| y < yl - 5) && ys_band.iter().any(|&y| y > yl + 5));
    // Text: title at the top centre, y label on the left, x label at the bottom.
    assert!(img.dark_in(300, 0, 500, 35) > 50, "title not drawn");
    let n = img.dark_in(0, 200, 30, 400);
    assert!(n > 10, "y label not drawn ({n})");
    assert!(img.dark_in(300, 570, 500, 600) > 20, "x label not drawn");
}

#[test]
fn log_plot_clips_non_positive_band_and_refuses_non_positive_y() {
    let x: Vec<f64> = (0..30).map(|k| k as f64).collect();
    let y: Vec<f64> = x.iter().map(|&k| 10f64.powf(-k / 10.0)).collect();
    let lo: Vec<f64> = y.iter().map(|v| v - 0.5).collect(); // mostly <= 0: clipped
    let hi: Vec<f64> = y.iter().map(|v| v * 2.0).collect();
    let p = LinePlot::new("log", "x", "y")
        .y_scale(Scale::Log10)
        .series(Series::new("s", x.clone(), y.clone()).with_band(lo, hi.clone()));
    let img = Img::from_png(&p.png_bytes(800, 600).unwrap());
    let band = over_white(series_color(0), BAND_ALPHA);
    // The clipped band reaches the bottom of the plot area on the right side.
    let bottom_band = (500..600)
        .filter(|&yy| close(img.px(700, yy), band, 2))
        .count();
    assert!(bottom_band > 0, "clipped band does not reach the bottom");

    let mut bad = y.clone();
    bad[3] = 0.0;
    let p = LinePlot::new("", "", "")
        .y_scale(Scale::Log10)
        .series(Series::new("s", x.clone(), bad));
    assert!(matches!(
        p.png_bytes(800, 600),
        Err(PlotError::NonPositiveOnLog { index: 3, .. })
    ));
    let mut badhi = hi;
    badhi[0] = -1.0;
    let mut lo2: Vec<f64> = y.iter().map(|v| v * 0.5).collect();
    lo2[0] = -2.0;
    let p = LinePlot::new("", "", "")
        .y_scale(Scale::Log10)
        .series(Series::new("s", x, y).with_band(lo2, badhi));
    assert!(matches!(
        p.png_bytes(800, 600),
        Err(PlotError::NonPositiveOnLog { .. })
    ));
}

#[test]
fn log_ticks_are_decades_or_mantissas() {
    let a = axis::Axis {
        lo: 1e-3,
        hi: 1e2,
        scale: Scale::Log10,
    };
    let (major, minor) = a.ticks(8);
    let vals: Vec<f64> = major.iter().map(|m| m.0).collect();
    assert_eq!(vals.len(), 6);
    for (v, e) in vals.iter().zip(-3..=2) {
        assert!((v / 10f64.powi(e) - 1.0).abs() < 1e-12);
    }
    assert_eq!(major[0].1, "0.001");
    assert_eq!(major[5].1, "100");
    assert!(minor.len() >= 40);
    let a = axis::Axis {
        lo: 1e-9,
        hi: 1e-5,
        scale: Scale::Log10,
    };
    let (major, _) = a.ticks(8);
    assert_eq!(major[0].1, "10^{−9}");
    // Less than a decade: 1-2-5 or every integer mantissa gets labelled.
    let a = axis::Axis {
        lo: 1.5,
        hi: 40.0,
        scale: Scale::Log10,
    };
    let (major, _) = a.ticks(6);
    assert!(major.iter().any(|m| m.1 == "2") && major.iter().any(|m| m.1 == "20"));
}

#[test]
fn linear_ticks_nice_and_clean() {
    let t = axis::linear_ticks(-0.05, 1.05, 6);
    let labels: Vec<&str> = t.iter().map(|t| t.1.as_str()).collect();
    assert_eq!(labels, ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
    let t = axis::linear_ticks(-3.0, 3.0, 6);
    assert!(t.iter().any(|t| t.1 == "0") && t.iter().any(|t| t.1 == "−2"));
}

#[test]
fn heat_map_zero_contour_follows_parabola() {
    let h = parabola_map();
    let bytes = h.png_bytes(800, 600).unwrap();
    let img = Img::from_png(&bytes);
    assert_eq!((img.w, img.h), (800, 600));
    let area = Rect::new(0.0, 0.0, 800.0, 600.0);
    let l = h.layout(area).unwrap();
    let mut hits = 0;
    let n = 25;
    for k in 0..n {
        let x = -0.9 + 1.8 * k as f64 / (n - 1) as f64;
        let (px, py) = l.to_px(x, x * x);
        if img.near(px, py, 2, CONTOUR_COLOR, 40) {
            hits += 1;
        }
    }
    assert_eq!(hits, n, "contour not on y = x^2");
    // Away from the curve: no contour colour; positive side red, negative side blue.
    let (px, py) = l.to_px(0.0, 0.8);
    assert!(!img.near(px, py, 6, CONTOUR_COLOR, 60));
    let c = img.px(px as i64, py as i64);
    assert!(c.0 > c.2 + 40, "f > 0 should be red, got {c:?}");
    let (px, py) = l.to_px(0.9, 0.1);
    let c = img.px(px as i64, py as i64);
    assert!(c.2 > c.0 + 40, "f < 0 should be blue, got {c:?}");
    // The extreme colours of the map appear (colour bar), and a tick label reads "0".
    assert!(img.count(ColorMap::Diverging.at(0.0), 3) > 20);
    assert!(img.count(ColorMap::Diverging.at(1.0), 3) > 20);
}

#[test]
fn marching_squares_exact_for_linear_field() {
    // f = y - x is linear: the interpolated crossings lie exactly on y = x.
    let x: Vec<f64> = (0..11).map(|i| i as f64 * 0.1).collect();
    let y = x.clone();
    let mut v = Vec::new();
    for &yy in &y {
        for &xx in &x {
            v.push(yy - xx + 0.013);
        }
    }
    let segs = contour_segments(&x, &y, &v, 0.0);
    assert!(segs.len() >= 10);
    for (a, b) in segs {
        assert!((a.1 - a.0 + 0.013).abs() < 1e-12 && (b.1 - b.0 + 0.013).abs() < 1e-12);
    }
    // Saddle: both diagonally opposite corners positive -> two segments in one cell.
    let segs = contour_segments(&[0.0, 1.0], &[0.0, 1.0], &[1.0, -1.0, -1.0, 1.0], 0.0);
    assert_eq!(segs.len(), 2);
    // NaN cells are skipped.
    let segs = contour_segments(&[0.0, 1.0], &[0.0, 1.0], &[1.0, f64::NAN, -1.0, -1.0], 0.0);
    assert!(segs.is_empty());
}

#[test]
fn histogram2d_counts_and_density() {
    let xs: Vec<f64> = (0..1000).map(|k| (k % 100) as f64 / 10.0).collect();
    let zs: Vec<f64> = (0..1000).map(|k| (k / 100) as f64 / 10.0).collect();
    let h = HeatMap::histogram2d(&xs, &zs, (0.0, 10.0), 10, (0.0, 1.0), 5, false).unwrap();
    assert_eq!(h.values.iter().sum::<f64>(), 1000.0);
    assert_eq!(h.colormap, ColorMap::Sequential);
    let d = HeatMap::histogram2d(&xs, &zs, (0.0, 10.0), 10, (0.0, 1.0), 5, true).unwrap();
    let integral: f64 = d.values.iter().sum::<f64>() * (1.0 * 0.2);
    assert!((integral - 1.0).abs() < 1e-12);
    let img = Img::from_png(&d.png_bytes(640, 480).unwrap());
    assert_eq!((img.w, img.h), (640, 480));
    assert!(img.count(ColorMap::Sequential.at(1.0), 3) > 20);
    assert!(HeatMap::histogram2d(&xs, &zs[..10], (0.0, 1.0), 2, (0.0, 1.0), 2, false).is_err());
    assert!(HeatMap::histogram2d(&[], &[], (0.0, 1.0), 2, (0.0, 1.0), 2, false).is_err());
    assert!(
        HeatMap::histogram2d(&[f64::NAN], &[0.0], (0.0, 1.0), 2, (0.0, 1.0), 2, false).is_err()
    );
}

#[test]
fn heat_map_errors_and_missing_cells() {
    let mut h = parabola_map();
    h.values.pop();
    assert!(matches!(
        h.png_bytes(800, 600),
        Err(PlotError::LengthMismatch { .. })
    ));
    let mut h = parabola_map();
    h.values[7] = f64::INFINITY;
    assert!(matches!(
        h.png_bytes(800, 600),
        Err(PlotError::NonFinite { index: 7, .. })
    ));
    let mut h = parabola_map();
    h.x.reverse();
    assert!(matches!(
        h.png_bytes(800, 600),
        Err(PlotError::InvalidParameter(_))
    ));
    let mut h = parabola_map();
    h.range = Some((0.1, 1.0)); // diverging range must straddle 0
    assert!(matches!(
        h.png_bytes(800, 600),
        Err(PlotError::InvalidParameter(_))
    ));
    // NaN is "no data": drawn grey.
    let mut h = parabola_map();
    for v in h.values.iter_mut().take(51 * 10) {
        *v = f64::NAN;
    }
    let img = Img::from_png(&h.png_bytes(800, 600).unwrap());
    assert!(img.count(Color::MISSING, 0) > 1000);
}

#[test]
fn interval_plot_both_groups_drawn() {
    for style in [IntervalStyle::Points, IntervalStyle::Bars] {
        let img = Img::from_png(&interval_plot().style(style).png_bytes(800, 600).unwrap());
        assert_eq!((img.w, img.h), (800, 600));
        let (c0, c1) = match style {
            IntervalStyle::Points => (series_color(0), series_color(1)),
            IntervalStyle::Bars => (
                series_color(0).lerp(Color::WHITE, 0.35),
                series_color(1).lerp(Color::WHITE, 0.35),
            ),
        };
        assert!(
            img.count(c0, 6) > 100,
            "{style:?}: first group colour missing"
        );
        assert!(
            img.count(c1, 6) > 100,
            "{style:?}: second group colour missing"
        );
        // Category labels under the axis.
        assert!(img.dark_in(60, 540, 790, 580) > 60);
    }
    let mut p = interval_plot();
    p.groups[1].upper.pop();
    assert!(matches!(
        p.png_bytes(800, 600),
        Err(PlotError::LengthMismatch { .. })
    ));
    let mut p = interval_plot();
    p.groups[0].lower[0] = 5.0;
    assert!(matches!(
        p.png_bytes(800, 600),
        Err(PlotError::InvalidParameter(_))
    ));
    let mut p = interval_plot();
    p.groups[0].mean[2] = f64::NAN;
    assert!(matches!(
        p.png_bytes(800, 600),
        Err(PlotError::NonFinite { index: 2, .. })
    ));
    let p = IntervalPlot::new("", "", "", &["a"]);
    assert!(matches!(p.png_bytes(800, 600), Err(PlotError::Empty(_))));
}

#[test]
fn histogram_bins_and_overlay_colours() {
    let h = histogram();
    let (edges, heights) = h.bin().unwrap();
    assert_eq!(edges.len(), 21);
    assert_eq!(heights[0].iter().sum::<f64>(), 200.0);
    assert_eq!(heights[1].iter().sum::<f64>(), 150.0);
    let mut hd = histogram();
    hd.density = true;
    let (edges, heights) = hd.bin().unwrap();
    let w = edges[1] - edges[0];
    assert!((heights[1].iter().sum::<f64>() * w - 1.0).abs() < 1e-12);
    let img = Img::from_png(&h.png_bytes(800, 600).unwrap());
    assert!(img.count(over_white(series_color(0), HIST_ALPHA), 2) > 2000);
    assert!(img.count(over_white(series_color(1), HIST_ALPHA), 2) > 2000);
    let mut bad = histogram();
    bad.groups[0].values[5] = f64::NAN;
    assert!(matches!(
        bad.png_bytes(800, 600),
        Err(PlotError::NonFinite { index: 5, .. })
    ));
    let mut bad = histogram();
    bad.groups[1].values.clear();
    assert!(matches!(bad.png_bytes(800, 600), Err(PlotError::Empty(_))));
    let mut bad = histogram();
    bad.bins = 0;
    assert!(bad.png_bytes(800, 600).is_err());
}

#[test]
fn panels_grid_renders_and_checks_fit() {
    let mut p = Panels::new(2, 3, "grid");
    for _ in 0..6 {
        p = p.push(parabola_map());
    }
    let img = Img::from_png(&p.png_bytes(1500, 900).unwrap());
    assert_eq!((img.w, img.h), (1500, 900));
    // Every cell shows the contour colour and the diverging map's red.
    for k in 0..6 {
        let r = p.cell(Rect::new(0.0, 0.0, 1500.0, 900.0), k);
        let mut black = 0;
        let mut red = 0;
        for y in r.y0 as i64..r.y1 as i64 {
            for x in r.x0 as i64..r.x1 as i64 {
                let c = img.px(x, y);
                if close(c, CONTOUR_COLOR, 20) {
                    black += 1;
                }
                if c.0 > 150 && c.2 < 100 {
                    red += 1;
                }
            }
        }
        assert!(
            black > 200 && red > 200,
            "panel {k}: black {black}, red {red}"
        );
    }
    let mixed = Panels::new(1, 3, "")
        .push(line_plot())
        .push(histogram())
        .push(interval_plot());
    assert_eq!(Img::from_png(&mixed.png_bytes(1500, 500).unwrap()).w, 1500);
    let too_many = Panels::new(1, 1, "").push(line_plot()).push(line_plot());
    assert!(matches!(
        too_many.png_bytes(800, 600),
        Err(PlotError::InvalidParameter(_))
    ));
    assert!(matches!(
        Panels::new(2, 2, "").png_bytes(800, 600),
        Err(PlotError::Empty(_))
    ));
    // An error inside a panel propagates.
    let bad = Panels::new(1, 2, "")
        .push(line_plot())
        .push(LinePlot::new("", "", ""));
    assert!(matches!(bad.png_bytes(800, 600), Err(PlotError::Empty(_))));
}

#[test]
fn byte_identical_renders() {
    let figs: Vec<Plot> = vec![
        line_plot().into(),
        line_plot().y_scale(Scale::Log10).into(),
        parabola_map().into(),
        interval_plot().into(),
        interval_plot().style(IntervalStyle::Bars).into(),
        histogram().into(),
    ];
    for f in &figs {
        assert_eq!(
            f.png_bytes(800, 600).unwrap(),
            f.png_bytes(800, 600).unwrap()
        );
    }
    let p = Panels::new(2, 3, "t")
        .push(figs[0].clone())
        .push(figs[2].clone());
    assert_eq!(
        p.png_bytes(900, 600).unwrap(),
        p.png_bytes(900, 600).unwrap()
    );
}

#[test]
fn line_plot_input_errors() {
    assert!(matches!(
        LinePlot::new("", "", "").png_bytes(800, 600),
        Err(PlotError::Empty(_))
    ));
    let p = LinePlot::new("", "", "").series(Series::new("e", vec![], vec![]));
    assert!(matches!(p.png_bytes(800, 600), Err(PlotError::Empty(_))));
    let p = LinePlot::new("", "", "").series(Series::new("m", vec![1.0, 2.0], vec![1.0]));
    assert!(matches!(
        p.png_bytes(800, 600),
        Err(PlotError::LengthMismatch {
            expected: 2,
            found: 1,
            ..
        })
    ));
    let p = LinePlot::new("", "", "").series(Series::new("n", vec![1.0, 2.0], vec![1.0, f64::NAN]));
    assert!(matches!(
        p.png_bytes(800, 600),
        Err(PlotError::NonFinite { index: 1, .. })
    ));
    let p = LinePlot::new("", "", "").series(
        Series::new("b", vec![1.0, 2.0], vec![1.0, 1.0]).with_band(vec![0.0], vec![2.0, 2.0]),
    );
    assert!(matches!(
        p.png_bytes(800, 600),
        Err(PlotError::LengthMismatch { .. })
    ));
    let p = LinePlot::new("", "", "").series(
        Series::new("b", vec![1.0, 2.0], vec![1.0, 1.0]).with_band(vec![0.0, 3.0], vec![2.0, 2.0]),
    );
    assert!(matches!(
        p.png_bytes(800, 600),
        Err(PlotError::InvalidParameter(_))
    ));
    assert!(matches!(
        line_plot().png_bytes(10, 600),
        Err(PlotError::InvalidSize { .. })
    ));
    // A single point is drawn as a marker, constant data gets a widened range.
    let p = LinePlot::new("", "", "").series(Series::new("one", vec![1.0], vec![1.0]));
    let img = Img::from_png(&p.png_bytes(400, 300).unwrap());
    assert!(img.count(series_color(0), 10) > 10);
}

#[test]
fn save_png_atomic_and_unwritable_path_named() {
    let d = tmp_dir("save");
    let path = d.join("fig.png");
    line_plot().save_png(&path, 800, 600).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(bytes, line_plot().png_bytes(800, 600).unwrap());
    // Overwrite in place, and nothing but the target remains in the folder.
    histogram().save_png(&path, 640, 480).unwrap();
    assert_eq!(Img::from_png(&std::fs::read(&path).unwrap()).w, 640);
    let names: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "left-over files: {names:?}");

    let bad = d.join("no_such_dir").join("fig.png");
    let err = line_plot().save_png(&bad, 800, 600).unwrap_err();
    assert!(matches!(err, PlotError::Io { .. }));
    assert!(
        err.to_string().contains("no_such_dir"),
        "path not named: {err}"
    );
    // A directory where the file should go.
    let err = line_plot().save_png(&d, 800, 600).unwrap_err();
    assert!(matches!(err, PlotError::Io { .. }));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn text_markup_and_vertical_text() {
    let mut c = Canvas::new(200, 200, Color::WHITE);
    text::draw_text(
        &mut c,
        "x^{2} F_{int}",
        10.0,
        10.0,
        20.0,
        Color::BLACK,
        text::HAlign::Left,
        text::VAlign::Top,
    );
    let dark = |c: &Canvas, x0: i64, y0: i64, x1: i64, y1: i64| {
        let mut n = 0;
        for y in y0..y1 {
            for x in x0..x1 {
                if c.pixel(x, y).is_some_and(|p| p.0 < 100) {
                    n += 1;
                }
            }
        }
        n
    };
    assert!(dark(&c, 0, 0, 200, 50) > 50);
    // Markup characters are not drawn literally: width is smaller than the raw string's.
    assert!(text::measure("x^{2}", 20.0).0 < text::measure("x^2", 20.0).0 + 1.0);
    let mut v = Canvas::new(100, 300, Color::WHITE);
    text::draw_text_vertical(&mut v, "vertical label", 50.0, 150.0, 16.0, Color::BLACK);
    // Tall and narrow ink.
    assert!(dark(&v, 35, 60, 65, 240) > 100);
    assert_eq!(dark(&v, 0, 0, 100, 40), 0);
    assert_eq!(dark(&v, 0, 0, 30, 300), 0);
}

#[test]
fn tick_labels_do_not_collide_in_narrow_frames() {
    for (w, lo, hi) in [
        (260.0, 0.0, 123456.0),
        (300.0, -0.00123, 0.00456),
        (400.0, 1e6, 1e6 + 3.0),
    ] {
        let outer = Rect::new(0.0, 0.0, w, 300.0);
        let xa = axis::Axis {
            lo,
            hi,
            scale: Scale::Linear,
        };
        let ya = axis::Axis {
            lo,
            hi,
            scale: Scale::Linear,
        };
        let fr = axis::Frame::layout(
            outer,
            "t",
            "x",
            "y",
            axis::Ticks::numeric(xa, 7),
            axis::Ticks::numeric(ya, 6),
            0.0,
            true,
        );
        let axis::Ticks::Numeric { major, .. } = &fr.xt else {
            panic!()
        };
        assert!(major.len() >= 2, "too few ticks for {lo}..{hi}");
        let ext: Vec<(f64, f64)> = major
            .iter()
            .map(|(v, s)| {
                let x = fr.px(xa.frac(*v));
                let half = text::measure(s, fr.sizes.tick).0 / 2.0;
                (x - half, x + half)
            })
            .collect();
        for p in ext.windows(2) {
            assert!(
                p[0].1 + 2.0 < p[1].0,
                "x labels overlap for {lo}..{hi}: {major:?}"
            );
        }
        assert!(ext.last().unwrap().1 <= w, "last x label clipped");
        // Every y label fits left of the plot and inside the image.
        let axis::Ticks::Numeric { major, .. } = &fr.yt else {
            panic!()
        };
        for (_, s) in major {
            let lw = text::measure(s, fr.sizes.tick).0;
            assert!(
                fr.plot.x0 - fr.sizes.tick_len - lw > 0.0,
                "y label '{s}' clipped"
            );
        }
    }
}

#[test]
fn overflowing_ranges_and_bin_counts_refused() {
    let p = LinePlot::new("", "", "").series(Series::new("s", vec![-1e308, 1e308], vec![1.0, 2.0]));
    assert!(matches!(
        p.png_bytes(400, 300),
        Err(PlotError::InvalidParameter(_))
    ));
    let mut h = histogram();
    h.bins = MAX_BINS + 1;
    assert!(matches!(
        h.png_bytes(400, 300),
        Err(PlotError::InvalidParameter(_))
    ));
    let mut hm = parabola_map();
    hm.values[0] = -1.5e308;
    hm.values[1] = 1.5e308;
    hm.colormap = ColorMap::Sequential;
    assert!(hm.png_bytes(400, 300).is_err());
    // Scientific labels use a true minus sign in the exponent.
    let t = axis::linear_ticks(1e-5, 5e-5, 4);
    assert!(t.iter().any(|(_, s)| s.contains("10^{−5}")), "{t:?}");
}
