//! The figures of a scene run, drawn from its realisations.
//!
//! `curvature.png`: per variant, the mean over realisations of `mean_j |G_j|` (log scale, what the paper's
//! renewing figure shows) and of `mean_j G_j` (the paper's `G-bar`, linear), each with its 95% confidence
//! interval of the mean (Student t), against time.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::io::plot::{Figure, LinePlot, Panels, Scale, Series};
use crate::scene::run::{mean_ci, SceneResult};

fn plot_error(e: crate::io::plot::PlotError) -> Error {
    Error::Io(format!("figure: {e}"))
}

/// Per variant: time, mean, lower, upper of `f(sample)` across realisations.
fn band(
    res: &SceneResult,
    variant: &str,
    f: impl Fn(&crate::scene::run::Sample) -> f64,
) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    let rs = res.of(variant);
    let rows = rs.iter().map(|r| r.samples.len()).min().unwrap_or(0);
    let (mut t, mut m, mut lo, mut hi) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for i in 0..rows {
        let v: Vec<f64> = rs.iter().map(|r| f(&r.samples[i])).collect();
        let (a, l, h) = mean_ci(&v);
        t.push(rs[0].samples[i].t);
        m.push(a);
        lo.push(l);
        hi.push(h);
    }
    (t, m, lo, hi)
}

/// Writes `curvature.png` into `out` and returns its path.
pub fn write_curvature_figure(res: &SceneResult, out: &Path) -> Result<PathBuf> {
    let n = res
        .realisations
        .iter()
        .filter(|r| r.variant == res.scene.variants[0].name)
        .count();
    let mut abs = LinePlot::new(
        &format!(
            "{}: mean |G| over {n} realisations (95% CI)",
            res.scene.name
        ),
        "time (h)",
        "mean_{j} |G_{j}|",
    )
    .y_scale(Scale::Log10);
    let mut signed = LinePlot::new(
        &format!("{}: mean point curvature G-bar (95% CI)", res.scene.name),
        "time (h)",
        "mean_{j} G_{j}",
    );
    for v in &res.scene.variants {
        let (t, m, lo, hi) = band(res, &v.name, |s| s.mean_abs_g);
        // A log axis needs positive values: the exactly flat lattice has |G| = 0; floor at 1e-16.
        let m: Vec<f64> = m.iter().map(|x| x.max(1e-16)).collect();
        let hi: Vec<f64> = hi.iter().map(|x| x.max(1e-16)).collect();
        abs = abs.series(Series::new(&v.name, t, m).with_band(lo, hi));
        let (t, m, lo, hi) = band(res, &v.name, |s| s.mean_g);
        signed = signed.series(Series::new(&v.name, t, m).with_band(lo, hi));
    }
    let path = out.join("curvature.png");
    Panels::new(1, 2, "")
        .push(abs)
        .push(signed)
        .save_png(&path, 1600, 600)
        .map_err(plot_error)?;
    Ok(path)
}
