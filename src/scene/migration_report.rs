//! The migration experiment's outputs: the measurements of [`crate::scene::migration`] pooled over the
//! realisations of each variant, as CSV, figures and a summary.
//!
//! Files written into the run's output folder:
//! - `migration_summary.csv`: per variant, the transits counted, the median, mean and 95% interval of the
//!   migration time, and the epithelial z statistics (below);
//! - `migration_times.csv`: every counted transit (variant, realisation, id, exit, arrival, time);
//! - `migration_speed.csv`: per variant and x bin, its region, the cells counted, the mean outward speed
//!   with its 95% interval of the mean (Student t);
//! - `z_by_x.csv`: per variant and x bin (`XY_BIN` wide), the 5%, 50% and 95% quantiles of epithelial z;
//! - `migration_ks.txt`: the two-sample Kolmogorov-Smirnov statistic of the first two variants'
//!   migration times, with its asymptotic p-value, and each variant's median;
//! - figures `z_distribution.png` (z-x and z-y, per variant: the paper's figures 7b, 7c),
//!   `migration_times.png` (the paper's 8a) and `migration_speed.png` (8b).
//!
//! The epithelial z statistics: `z_range_98` is the span of the central 98% of all sampled epithelial z
//! (quantiles 1% to 99%), robust to the odd cell lifted out of the sheet before anoikis removes it;
//! `z_range_full` is the full span; `z_profile_range` is the spread of the median z across the x bins
//! (how much the sheet bends along the migration axis). Quantiles are read off `Z_BIN`-high bins.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::{Error, Result};
use crate::io::plot::{
    ColorMap, Figure, HeatMap, HistGroup, Histogram, IntervalGroup, IntervalPlot, Panels,
};
use crate::io::vtk::write_atomic;
use crate::lifecycle::{region, Region};
use crate::scene::migration::{MigrationData, XY_BIN, Z_BIN};
use crate::scene::run::{mean_ci, SceneResult};
use crate::scene::stats::{ks_two_sample, median};

/// One variant's pooled measurements and their summary.
#[derive(Clone, Debug)]
pub struct VariantMigration {
    pub name: String,
    pub realisations: usize,
    pub data: MigrationData,
    /// Migration times (h) of every counted transit.
    pub times: Vec<f64>,
    pub median_time: f64,
    /// Mean and 95% interval of the mean.
    pub mean_time: (f64, f64, f64),
    pub z_range_98: f64,
    pub z_range_full: f64,
    pub z_profile_range: f64,
    /// Per speed bin: `(x_lo, x_hi, region, cells, mean, lo, hi)`.
    pub speed: Vec<SpeedBin>,
}

/// The outward speed in one x bin.
#[derive(Clone, Copy, Debug)]
pub struct SpeedBin {
    pub x_lo: f64,
    pub x_hi: f64,
    /// The region of the bin's centre.
    pub region: Region,
    pub cells: usize,
    pub mean: f64,
    pub lo: f64,
    pub hi: f64,
}

/// The whole migration report.
#[derive(Clone, Debug)]
pub struct MigrationReport {
    pub variants: Vec<VariantMigration>,
    /// The KS statistic `D` and p-value of the first two variants' migration times.
    pub ks: Option<(f64, f64)>,
}

fn region_name(r: Region) -> &'static str {
    match r {
        Region::Proliferative => "proliferative",
        Region::Migratory => "migratory",
        Region::Death => "death",
    }
}

/// Pools each variant's realisations and summarises them.
pub fn summarise(res: &SceneResult) -> Result<MigrationReport> {
    let mut variants = Vec::new();
    for v in &res.scene.variants {
        let rs = res.of(&v.name);
        let mut pooled: Option<MigrationData> = None;
        for r in &rs {
            let d = r.migration.as_ref().ok_or_else(|| {
                Error::invalid(format!(
                    "variant `{}` realisation {} has no migration measurements",
                    v.name, r.index
                ))
            })?;
            match pooled.as_mut() {
                None => pooled = Some(d.clone()),
                Some(p) => p.merge(d)?,
            }
        }
        let data = pooled.ok_or_else(|| Error::invalid("a variant without realisations"))?;
        let times: Vec<f64> = data.transits.iter().map(|t| t.time()).collect();
        let medians: Vec<f64> = (0..data.nx)
            .map(|ix| data.z_quantile(ix, ix + 1, 0.5))
            .filter(|z| z.is_finite())
            .collect();
        let z_profile_range = if medians.is_empty() {
            f64::NAN
        } else {
            medians.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                - medians.iter().cloned().fold(f64::INFINITY, f64::min)
        };
        let w = data.config.speed_bin;
        let speed = data
            .speeds
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let (x_lo, x_hi) = (k as f64 * w, ((k + 1) as f64 * w).min(data.lx));
                let (mean, lo, hi) = mean_ci(s);
                SpeedBin {
                    x_lo,
                    x_hi,
                    region: region(0.5 * (x_lo + x_hi), data.x_c, data.h_p, data.h_m),
                    cells: s.len(),
                    mean,
                    lo,
                    hi,
                }
            })
            .collect();
        variants.push(VariantMigration {
            name: v.name.clone(),
            realisations: rs.len(),
            median_time: median(&times),
            mean_time: mean_ci(&times),
            z_range_98: data.z_quantile(0, data.nx, 0.99) - data.z_quantile(0, data.nx, 0.01),
            z_range_full: data.z_quantile(0, data.nx, 1.0) - data.z_quantile(0, data.nx, 0.0),
            z_profile_range,
            speed,
            times,
            data,
        });
    }
    let ks = (variants.len() >= 2).then(|| ks_two_sample(&variants[0].times, &variants[1].times));
    Ok(MigrationReport { variants, ks })
}

fn io(path: &Path) -> impl Fn(crate::io::plot::PlotError) -> Error + '_ {
    move |e| Error::Io(format!("{}: {e}", path.display()))
}

/// Writes the files listed in the module documentation and returns the report.
pub fn write(res: &SceneResult, out: &Path) -> Result<MigrationReport> {
    let rep = summarise(res)?;
    let mut s = String::from(
        "variant,realisations,transits,median_time,mean_time,mean_time_lo,mean_time_hi,z_range_98,z_range_full,z_profile_range,z_outside,samples\n",
    );
    for v in &rep.variants {
        let _ = writeln!(
            s,
            "{},{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{},{}",
            v.name,
            v.realisations,
            v.times.len(),
            v.median_time,
            v.mean_time.0,
            v.mean_time.1,
            v.mean_time.2,
            v.z_range_98,
            v.z_range_full,
            v.z_profile_range,
            v.data.z_outside,
            v.data.samples
        );
    }
    write_atomic(&out.join("migration_summary.csv"), s.as_bytes())?;

    let mut s = String::from("variant,realisation,id,exit,arrival,time\n");
    for v in &res.scene.variants {
        for r in res.of(&v.name) {
            for t in r.migration.iter().flat_map(|d| &d.transits) {
                let _ = writeln!(
                    s,
                    "{},{},{},{:e},{:e},{:e}",
                    v.name,
                    r.index,
                    t.id,
                    t.exit,
                    t.arrival,
                    t.time()
                );
            }
        }
    }
    write_atomic(&out.join("migration_times.csv"), s.as_bytes())?;

    let mut s =
        String::from("variant,x_lo,x_hi,region,cells,mean_speed,mean_speed_lo,mean_speed_hi\n");
    for v in &rep.variants {
        for b in &v.speed {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{:e},{:e},{:e}",
                v.name,
                b.x_lo,
                b.x_hi,
                region_name(b.region),
                b.cells,
                b.mean,
                b.lo,
                b.hi
            );
        }
    }
    write_atomic(&out.join("migration_speed.csv"), s.as_bytes())?;

    let mut s = String::from("variant,x_lo,x_hi,z_p05,z_median,z_p95\n");
    for v in &rep.variants {
        let d = &v.data;
        for ix in 0..d.nx {
            let _ = writeln!(
                s,
                "{},{},{},{:e},{:e},{:e}",
                v.name,
                ix as f64 * XY_BIN,
                ((ix + 1) as f64 * XY_BIN).min(d.lx),
                d.z_quantile(ix, ix + 1, 0.05),
                d.z_quantile(ix, ix + 1, 0.5),
                d.z_quantile(ix, ix + 1, 0.95)
            );
        }
    }
    write_atomic(&out.join("z_by_x.csv"), s.as_bytes())?;

    let mut s = String::new();
    for v in &rep.variants {
        let _ = writeln!(
            s,
            "{}: {} transits, median migration time {:.2} h",
            v.name,
            v.times.len(),
            v.median_time
        );
    }
    if let Some((d, p)) = rep.ks {
        let _ = writeln!(
            s,
            "two-sample Kolmogorov-Smirnov, {} against {}: D = {d:.4}, p = {p:.4}",
            rep.variants[0].name, rep.variants[1].name
        );
    }
    write_atomic(&out.join("migration_ks.txt"), s.as_bytes())?;

    write_figures(&rep, out)?;
    Ok(rep)
}

/// A z-x or z-y heat map of sample fractions, cropped to the occupied z bins (with a margin).
fn z_map(
    d: &MigrationData,
    counts: &[u64],
    n_in: usize,
    bin: f64,
    title: &str,
    axis: &str,
) -> HeatMap {
    let rows: Vec<usize> = (0..d.nz)
        .filter(|iz| (0..n_in).any(|i| counts[iz * n_in + i] > 0))
        .collect();
    let (lo, hi) = match (rows.first(), rows.last()) {
        (Some(a), Some(b)) => (a.saturating_sub(10), (b + 11).min(d.nz)),
        _ => (d.nz / 2 - 10, d.nz / 2 + 10),
    };
    let total: u64 = counts.iter().sum::<u64>().max(1);
    let x: Vec<f64> = (0..n_in).map(|i| (i as f64 + 0.5) * bin).collect();
    let y: Vec<f64> = (lo..hi)
        .map(|iz| d.z_lo() + (iz as f64 + 0.5) * Z_BIN)
        .collect();
    let mut values = Vec::with_capacity(x.len() * y.len());
    for iz in lo..hi {
        for i in 0..n_in {
            values.push(counts[iz * n_in + i] as f64 / total as f64);
        }
    }
    let mut h = HeatMap::new(x, y, values).labels(
        title,
        &format!("{axis} (CD)"),
        "z (CD)",
        "fraction of samples",
    );
    h.colormap = ColorMap::Sequential;
    h.contour = None;
    h
}

fn write_figures(rep: &MigrationReport, out: &Path) -> Result<()> {
    let mut panels = Panels::new(rep.variants.len(), 2, "");
    for v in &rep.variants {
        let d = &v.data;
        let n = v.realisations;
        panels = panels
            .push(z_map(
                d,
                &d.zx,
                d.nx,
                XY_BIN,
                &format!(
                    "{}: epithelial z-x ({} samples, {n} realisations)",
                    v.name, d.samples
                ),
                "x",
            ))
            .push(z_map(
                d,
                &d.zy,
                d.ny,
                XY_BIN,
                &format!("{}: epithelial z-y", v.name),
                "y",
            ));
    }
    let path = out.join("z_distribution.png");
    panels
        .save_png(&path, 1600, 500 * rep.variants.len() as u32)
        .map_err(io(&path))?;

    let path = out.join("migration_times.png");
    if rep.variants.iter().any(|v| !v.times.is_empty()) {
        let mut h = Histogram::new(
            "Migration time through the migratory region",
            "migration time (h)",
            "density",
            30,
        );
        h.density = true;
        for v in &rep.variants {
            if !v.times.is_empty() {
                h = h.group(HistGroup::new(
                    &format!(
                        "{} (n = {}, median {:.1} h)",
                        v.name,
                        v.times.len(),
                        v.median_time
                    ),
                    v.times.clone(),
                ));
            }
        }
        h.save_png(&path, 1000, 650).map_err(io(&path))?;
    }

    let path = out.join("migration_speed.png");
    let first = &rep.variants[0];
    let labels: Vec<String> = first
        .speed
        .iter()
        .map(|b| {
            let r = region_name(b.region)[..1].to_uppercase();
            format!("{:.0}-{:.0} {r}", b.x_lo, b.x_hi)
        })
        .collect();
    let refs: Vec<&str> = labels.iter().map(|s| s.as_str()).collect();
    let mut p = IntervalPlot::new(
        "Outward migration speed by x bin (P, M, D: region; 95% CI over cells)",
        "x bin (CD)",
        "speed away from the centre line (CD/h)",
        &refs,
    );
    // A bin with fewer than two cells has no interval; one without cells is drawn at 0 with none.
    let finite = |v: f64, m: f64| if v.is_finite() { v } else { m };
    for v in &rep.variants {
        let m: Vec<f64> = v.speed.iter().map(|b| finite(b.mean, 0.0)).collect();
        let lo: Vec<f64> = v
            .speed
            .iter()
            .zip(&m)
            .map(|(b, m)| finite(b.lo, *m))
            .collect();
        let hi: Vec<f64> = v
            .speed
            .iter()
            .zip(&m)
            .map(|(b, m)| finite(b.hi, *m))
            .collect();
        p = p.group(IntervalGroup::new(&v.name, m, lo, hi));
    }
    p.save_png(&path, 1400, 650).map_err(io(&path))?;
    Ok(())
}
