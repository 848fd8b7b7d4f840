//! Running a scene: every variant, every realisation, sampled time series, VTK frames, and summaries.
//!
//! Realisation `k` of a variant uses seed `seed + k`, so every variant sees the same initial tissues and a
//! run is reproducible bit for bit. Realisations run on up to `threads` threads; each is independent and
//! single-threaded, so the result does not depend on the thread count.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::integrate::EventCounts;
use crate::io::vtk::{write_atomic, write_vtu, PointData};
use crate::model::{Model, StepOptions};
use crate::scene::file::{Scene, Variant};
use crate::scene::lattice::new_lattice;
use crate::scene::migration::{MigrationData, Tracker};
use crate::tissue::Kind;

/// One row of a realisation's time series.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    pub t: f64,
    /// `mean_j G_j` over the epithelial surface vertices (the paper's formula).
    pub mean_g: f64,
    /// `mean_j |G_j|` (what the log-scale figures show).
    pub mean_abs_g: f64,
    pub spring: f64,
    pub bending: f64,
    /// Nodes by kind: ghost, stromal, epithelial.
    pub kinds: [usize; 3],
    /// Epithelial cells by state: proliferative, differentiated, apoptotic.
    pub states: [usize; 3],
    /// Range of the epithelial z (max - min).
    pub z_range: f64,
    pub events: EventCounts,
}

/// The time series of one realisation.
#[derive(Clone, Debug)]
pub struct Realisation {
    pub variant: String,
    pub index: u32,
    pub seed: u64,
    pub samples: Vec<Sample>,
    /// The migration measurements, when the scene asks for them (`[measure.migration]`).
    pub migration: Option<MigrationData>,
}

/// How to run a scene.
#[derive(Clone, Debug)]
pub struct RunConfig {
    pub out: PathBuf,
    /// Overrides of the scene's run section.
    pub realisations: Option<u32>,
    pub seed: Option<u64>,
    pub duration: Option<f64>,
    /// Write VTK frames of realisation 0 (every `frame_every` h of the scene).
    pub frames: bool,
    /// Print progress to stderr.
    pub progress: bool,
    pub threads: usize,
    /// Write `r<k>.ckpt` beside each CSV every this many hours (None: never).
    pub checkpoint_every: Option<f64>,
    /// Continue each realisation from its checkpoint where one exists.
    pub resume: bool,
}

/// Takes a sample of the model's current state.
pub fn sample(m: &mut Model) -> Result<Sample> {
    let n = m.len();
    let (mut g, mut a) = (vec![0.0; n], vec![0.0; n]);
    m.curvature(&mut g, &mut a)?;
    let e = m.energies()?;
    let t = m.tissue();
    let (mut sum, mut sum_abs, mut count) = (0.0, 0.0, 0usize);
    for (gj, aj) in g.iter().zip(&a) {
        if *aj > 0.0 {
            sum += gj;
            sum_abs += gj.abs();
            count += 1;
        }
    }
    let mut states = [0; 3];
    let (mut zmin, mut zmax) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..n {
        if t.kinds()[i] == Kind::Epithelial {
            states[t.states()[i] as usize] += 1;
            zmin = zmin.min(t.positions()[i][2]);
            zmax = zmax.max(t.positions()[i][2]);
        }
    }
    let c = count.max(1) as f64;
    Ok(Sample {
        t: t.time(),
        mean_g: sum / c,
        mean_abs_g: sum_abs / c,
        spring: e.spring,
        bending: e.bending,
        kinds: t.count_by_kind(),
        states,
        z_range: if zmax >= zmin { zmax - zmin } else { 0.0 },
        events: m.events(),
    })
}

/// Builds the model of realisation `seed` of a variant.
pub fn build_model(scene: &Scene, v: &Variant, seed: u64) -> Result<Model> {
    let t = new_lattice(scene.size, scene.perturb, v.params, seed)?;
    let mut m = Model::new(t)?;
    let pin_height = if v.pin {
        m.mean_epithelial_height()
    } else {
        None
    };
    m.set_options(StepOptions {
        turnover: v.turnover,
        pin_height,
        z_anchor: v.z_anchor,
    })?;
    m.set_method(v.method)?;
    Ok(m)
}

/// The CSV header of a time series.
pub const CSV_HEADER: &str = "t,mean_G,mean_abs_G,spring_energy,bending_energy,ghost,stromal,epithelial,proliferative,differentiated,apoptotic,epithelial_z_range,divisions,apoptosis_onsets,apoptotic_removals,anoikis_removals,rebuilds,repairs";

/// Renders samples as CSV (full precision, so that files can be compared bit for bit).
pub fn csv(samples: &[Sample]) -> String {
    let mut s = String::with_capacity(200 * samples.len() + 200);
    s.push_str(CSV_HEADER);
    s.push('\n');
    for x in samples {
        let e = &x.events;
        let _ = writeln!(
            s,
            "{},{:e},{:e},{:e},{:e},{},{},{},{},{},{},{:e},{},{},{},{},{},{}",
            x.t,
            x.mean_g,
            x.mean_abs_g,
            x.spring,
            x.bending,
            x.kinds[0],
            x.kinds[1],
            x.kinds[2],
            x.states[0],
            x.states[1],
            x.states[2],
            x.z_range,
            e.divisions,
            e.apoptosis_onsets,
            e.apoptotic_removals,
            e.anoikis_removals,
            e.rebuilds,
            e.repairs
        );
    }
    s
}

/// Parses what [`csv`] wrote (exactly: every number is printed in its shortest round-trip form).
pub fn parse_csv(text: &str) -> Result<Vec<Sample>> {
    let bad = |l: usize| Error::Io(format!("time series line {l} is malformed"));
    let mut out = Vec::new();
    for (l, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 18 {
            return Err(bad(l + 1));
        }
        let x = |i: usize| f[i].parse::<f64>().map_err(|_| bad(l + 1));
        let u = |i: usize| f[i].parse::<u64>().map_err(|_| bad(l + 1));
        out.push(Sample {
            t: x(0)?,
            mean_g: x(1)?,
            mean_abs_g: x(2)?,
            spring: x(3)?,
            bending: x(4)?,
            kinds: [u(5)? as usize, u(6)? as usize, u(7)? as usize],
            states: [u(8)? as usize, u(9)? as usize, u(10)? as usize],
            z_range: x(11)?,
            events: EventCounts {
                divisions: u(12)?,
                apoptosis_onsets: u(13)?,
                apoptotic_removals: u(14)?,
                anoikis_removals: u(15)?,
                rebuilds: u(16)?,
                repairs: u(17)?,
            },
        });
    }
    Ok(out)
}

/// Writes the current state as a `.vtu` frame: nodes with kind, state, id, G, A; the `S^E` triangles.
pub fn write_frame(m: &Model, path: &Path) -> Result<()> {
    let n = m.len();
    let (mut g, mut a) = (vec![0.0; n], vec![0.0; n]);
    m.curvature(&mut g, &mut a)?;
    let t = m.tissue();
    let kind: Vec<i64> = t.kinds().iter().map(|&k| k as i64).collect();
    let state: Vec<i64> = t.states().iter().map(|&s| s as i64).collect();
    let id: Vec<i64> = t.ids().iter().map(|&i| i as i64).collect();
    // Triangles that straddle the periodic boundary would be drawn across the box: leave them out of the
    // picture (the physics uses all of them).
    let tris: Vec<[u32; 3]> = m
        .surface()
        .iter()
        .filter(|tr| tr.shift.iter().all(|s| *s == [0, 0]))
        .map(|tr| tr.v)
        .collect();
    write_vtu(
        path,
        t.positions(),
        &[
            PointData::Int("kind", &kind),
            PointData::Int("state", &state),
            PointData::Int("id", &id),
            PointData::Float("G", &g),
            PointData::Float("A", &a),
        ],
        &tris,
    )
}

fn pvd(frames: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n",
    );
    for (t, f) in frames {
        let _ = writeln!(s, "<DataSet timestep=\"{t}\" part=\"0\" file=\"{f}\"/>");
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    s
}

/// Runs one realisation, sampling every `sample_every` hours; writes frames when `frames_dir` is given.
#[allow(clippy::too_many_arguments)]
pub fn run_realisation(
    scene: &Scene,
    v: &Variant,
    index: u32,
    seed: u64,
    duration: f64,
    frames_dir: Option<&Path>,
    checkpoint: Option<(&Path, u64, bool)>,
    progress: impl FnMut(f64),
) -> Result<Realisation> {
    run_realisation_keeping(
        scene, v, index, seed, duration, frames_dir, checkpoint, None, progress,
    )
}

/// [`run_realisation`]; when a step fails and `partial` is given, the samples taken until then are
/// written there (the CSV of the time series, as far as it got) and the error says so.
#[allow(clippy::too_many_arguments)]
pub fn run_realisation_keeping(
    scene: &Scene,
    v: &Variant,
    index: u32,
    seed: u64,
    duration: f64,
    frames_dir: Option<&Path>,
    checkpoint: Option<(&Path, u64, bool)>,
    partial: Option<&Path>,
    mut progress: impl FnMut(f64),
) -> Result<Realisation> {
    let dt = v.params.dt;
    let steps_total = (duration / dt).round() as u64;
    let every = ((scene.sample_every / dt).round() as u64).max(1);
    // Resume: the model, the samples so far and the migration tracker from the checkpoint.
    let resumed = match checkpoint {
        Some((path, _, true)) if path.exists() => {
            let bytes =
                std::fs::read(path).map_err(|e| Error::Io(format!("{}: {e}", path.display())))?;
            let (mut m, user) = Model::restore(&bytes)
                .map_err(|e| Error::Io(format!("{}: {e}", path.display())))?;
            // The checkpoint restores its method; a scene edited since then runs the variant's.
            m.set_method(v.method)?;
            let text = String::from_utf8(user)
                .map_err(|_| Error::Io(format!("{}: samples are not text", path.display())))?;
            let (series, tracker) = match text.find(TRACKER_MARK) {
                Some(k) => (&text[..k + 1], Some(&text[k + 1..])),
                None => (text.as_str(), None),
            };
            let tracker = match (scene.migration, tracker) {
                (None, _) => None,
                (Some(_), Some(tt)) => Some(
                    Tracker::from_text(tt)
                        .map_err(|e| Error::Io(format!("{}: {e}", path.display())))?,
                ),
                (Some(_), None) => {
                    return Err(Error::Io(format!(
                        "{}: the scene measures migration but the checkpoint has no tracker state",
                        path.display()
                    )))
                }
            };
            Some((m, parse_csv(series)?, tracker))
        }
        _ => None,
    };
    let (mut m, mut samples, mut tracker, mut done) = match resumed {
        Some((m, samples, tracker)) => {
            let done = m.tissue().steps();
            (m, samples, tracker, done)
        }
        None => {
            let mut m = build_model(scene, v, seed)?;
            let first = sample(&mut m)?;
            let tracker = match scene.migration {
                Some(c) => Some(Tracker::new(c, m.tissue())?),
                None => None,
            };
            (m, vec![first], tracker, 0)
        }
    };
    // Steps between observations: the tracking interval when migration is measured (it divides the
    // sampling interval: checked by the scene), else the sampling interval.
    let chunk = match scene.migration {
        Some(c) => ((c.track_every / dt).round() as u64).clamp(1, every),
        None => every,
    };
    let user_bytes = |samples: &[Sample], tracker: &Option<Tracker>| {
        let mut s = csv(samples);
        if let Some(t) = tracker {
            s.push_str(&t.to_text());
        }
        s.into_bytes()
    };
    let frame_every = if scene.frame_every > 0.0 {
        ((scene.frame_every / dt).round() as u64).max(1)
    } else {
        0
    };
    let mut frames = Vec::new();
    let frame = |m: &Model, step: u64, frames: &mut Vec<(f64, String)>| -> Result<()> {
        if let Some(dir) = frames_dir {
            if frame_every > 0 && step % frame_every == 0 {
                let name = format!("frame_{:06}.vtu", frames.len());
                write_frame(m, &dir.join("frames").join(&name))?;
                frames.push((m.tissue().time(), format!("frames/{name}")));
            }
        }
        Ok(())
    };
    frame(&m, done, &mut frames)?;
    while done < steps_total {
        let k = chunk.min(steps_total - done);
        let t0 = m.tissue().time();
        if let Err(e) = m.step(k) {
            let mut e = e.context(&format!(
                "variant `{}` realisation {index} (seed {seed}), in the {k} steps from t = {t0} h",
                v.name
            ));
            if let Some(path) = partial {
                let last = samples.last().map_or(0.0, |x| x.t);
                e = match write_atomic(path, csv(&samples).as_bytes()) {
                    Ok(()) => e.context(&format!(
                        "the samples until t = {last} h are in {}",
                        path.display()
                    )),
                    Err(w) => e.context(&format!("the samples so far could not be written: {w}")),
                };
            }
            return Err(e);
        }
        done += k;
        if let Some(t) = tracker.as_mut() {
            t.observe(m.tissue(), done % every == 0);
        }
        if done % every != 0 && done < steps_total {
            continue;
        }
        samples.push(sample(&mut m)?);
        frame(&m, done, &mut frames)?;
        if let Some((path, ck_every, _)) = checkpoint {
            if ck_every > 0 && done % ck_every == 0 && done < steps_total {
                write_atomic(path, &m.checkpoint(user_bytes(&samples, &tracker)))?;
            }
        }
        progress(done as f64 / steps_total as f64);
    }
    if let Some(dir) = frames_dir {
        if !frames.is_empty() {
            write_atomic(&dir.join("frames.pvd"), pvd(&frames).as_bytes())?;
        }
    }
    Ok(Realisation {
        variant: v.name.clone(),
        index,
        seed,
        samples,
        migration: tracker.map(Tracker::finish),
    })
}

/// Where a checkpoint's tracker state starts, after its time series.
const TRACKER_MARK: &str = "\nmigration-tracker ";

/// Mean and 95% confidence interval of the mean (Student t) of `x`.
pub fn mean_ci(x: &[f64]) -> (f64, f64, f64) {
    let n = x.len();
    if n == 0 {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let m = x.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return (m, m, m);
    }
    let var = x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1) as f64;
    let half = t975(n - 1) * (var / n as f64).sqrt();
    (m, m - half, m + half)
}

/// The 0.975 quantile of Student's t with `df` degrees of freedom.
fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    if df == 0 {
        f64::NAN
    } else if df <= 30 {
        T[df - 1]
    } else {
        1.960 + 2.5 / df as f64
    }
}

/// One progress line: a bar redrawn in place on a terminal, a plain line otherwise (logs).
fn print_progress(name: &str, f: f64, done: usize, total: usize, start: std::time::Instant) {
    let el = start.elapsed().as_secs_f64();
    let eta = if f > 0.0 {
        el * (1.0 - f) / f
    } else {
        f64::NAN
    };
    let width = 30;
    let filled = ((f * width as f64).round() as usize).min(width);
    let bar: String = "#".repeat(filled) + &".".repeat(width - filled);
    let line = format!(
        "  {name} [{bar}] {:5.1}%  {done}/{total} realisations  {el:.0} s elapsed, about {eta:.0} s left",
        100.0 * f
    );
    if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        eprint!("\r{line}");
    } else {
        eprintln!("{line}");
    }
}

/// Everything a scene run produced.
#[derive(Clone, Debug)]
pub struct SceneResult {
    pub scene: Scene,
    pub realisations: Vec<Realisation>,
}

impl SceneResult {
    /// The realisations of variant `name`.
    pub fn of(&self, name: &str) -> Vec<&Realisation> {
        self.realisations
            .iter()
            .filter(|r| r.variant == name)
            .collect()
    }
}

/// Runs every variant and realisation of `scene`, writing CSV (and frames) under `cfg.out/<variant>/`.
pub fn run_scene(scene: &Scene, cfg: &RunConfig) -> Result<SceneResult> {
    let n = cfg.realisations.unwrap_or(scene.realisations);
    let seed0 = cfg.seed.unwrap_or(scene.seed);
    let duration = cfg.duration.unwrap_or(scene.duration);
    if !(duration.is_finite() && duration > 0.0) {
        return Err(Error::invalid(format!(
            "`--duration` = {duration} must be finite and > 0"
        )));
    }
    if n == 0 {
        return Err(Error::invalid("`--realisations` = 0 must be >= 1"));
    }
    let mk = |d: &Path| {
        std::fs::create_dir_all(d).map_err(|e| Error::Io(format!("{}: {e}", d.display())))
    };
    let mut jobs = Vec::new();
    for v in &scene.variants {
        let dir = cfg.out.join(&v.name);
        mk(&dir)?;
        if cfg.frames && scene.frame_every > 0.0 {
            mk(&dir.join("r0").join("frames"))?;
        }
        for k in 0..n {
            jobs.push((v.clone(), k, dir.clone()));
        }
    }
    let total = jobs.len();
    let threads = cfg.threads.max(1).min(total);
    let next = std::sync::atomic::AtomicUsize::new(0);
    let finished = std::sync::atomic::AtomicUsize::new(0);
    let results: std::sync::Mutex<Vec<Option<Result<Realisation>>>> =
        std::sync::Mutex::new((0..total).map(|_| None).collect());
    let start = std::time::Instant::now();
    let fractions = std::sync::Mutex::new(vec![0.0f64; total]);
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| loop {
                let j = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                if j >= total {
                    break;
                }
                let (v, k, dir) = &jobs[j];
                let frames =
                    (cfg.frames && *k == 0 && scene.frame_every > 0.0).then(|| dir.join("r0"));
                let mut last = std::time::Instant::now();
                let ckpt = dir.join(format!("r{k}.ckpt"));
                let ck_steps = cfg.checkpoint_every.map(|h| {
                    let dt = v.params.dt;
                    let every = ((scene.sample_every / dt).round() as u64).max(1);
                    (((h / dt).round() as u64).max(1)).div_ceil(every) * every
                });
                let ck = (cfg.checkpoint_every.is_some() || cfg.resume)
                    .then(|| (ckpt.as_path(), ck_steps.unwrap_or(0), cfg.resume));
                let partial = dir.join(format!("r{k}.partial.csv"));
                // A partial series left by an earlier run that failed is not this run's.
                let _ = std::fs::remove_file(&partial);
                let r = run_realisation_keeping(
                    scene,
                    v,
                    *k,
                    seed0 + *k as u64,
                    duration,
                    frames.as_deref(),
                    ck,
                    Some(partial.as_path()),
                    |f| {
                        if let Ok(mut p) = fractions.lock() {
                            p[j] = f;
                        }
                        if cfg.progress && last.elapsed().as_secs_f64() > 1.0 {
                            last = std::time::Instant::now();
                            let overall = fractions
                                .lock()
                                .map(|p| p.iter().sum::<f64>() / total as f64)
                                .unwrap_or(0.0);
                            print_progress(
                                &scene.name,
                                overall,
                                finished.load(std::sync::atomic::Ordering::SeqCst),
                                total,
                                start,
                            );
                        }
                    },
                )
                .and_then(|r| {
                    write_atomic(&dir.join(format!("r{k}.csv")), csv(&r.samples).as_bytes())?;
                    Ok(r)
                });
                if let Ok(mut p) = fractions.lock() {
                    p[j] = 1.0;
                }
                finished.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                results.lock().map(|mut g| g[j] = Some(r)).ok();
            });
        }
    });
    if cfg.progress {
        print_progress(&scene.name, 1.0, total, total, start);
        if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
            eprintln!();
        }
    }
    let results = results
        .into_inner()
        .map_err(|_| Error::invalid("a realisation thread panicked"))?;
    let mut out = Vec::with_capacity(total);
    let mut failed: Vec<Error> = Vec::new();
    for r in results {
        match r.ok_or_else(|| Error::invalid("a realisation did not run"))? {
            Ok(r) => out.push(r),
            Err(e) => failed.push(e),
        }
    }
    // Every failure is named (the realisations that ran have written their CSV); the first keeps its kind.
    if let Some(first) = failed.first().cloned() {
        if failed.len() == 1 {
            return Err(first);
        }
        let rest: Vec<String> = failed[1..].iter().map(|e| e.to_string()).collect();
        return Err(first.context(&format!(
            "{} of {total} realisations failed (the others wrote their CSV); the others: [{}]; the first",
            failed.len(),
            rest.join("; ")
        )));
    }
    let res = SceneResult {
        scene: scene.clone(),
        realisations: out,
    };
    write_summary(&res, &cfg.out)?;
    crate::scene::figures::write_curvature_figure(&res, &cfg.out)?;
    if scene.migration.is_some() {
        crate::scene::migration_report::write(&res, &cfg.out)?;
    }
    Ok(res)
}

/// `summary.csv`: per variant and sample time, mean and 95% interval over realisations of mean |G| and
/// mean G, and the mean epithelial count.
pub fn write_summary(res: &SceneResult, out: &Path) -> Result<()> {
    let mut s = String::from(
        "variant,t,mean_abs_G,mean_abs_G_lo,mean_abs_G_hi,mean_G,mean_G_lo,mean_G_hi,epithelial\n",
    );
    for v in &res.scene.variants {
        let rs = res.of(&v.name);
        let rows = rs.iter().map(|r| r.samples.len()).min().unwrap_or(0);
        for i in 0..rows {
            let abs: Vec<f64> = rs.iter().map(|r| r.samples[i].mean_abs_g).collect();
            let g: Vec<f64> = rs.iter().map(|r| r.samples[i].mean_g).collect();
            let e: Vec<f64> = rs.iter().map(|r| r.samples[i].kinds[2] as f64).collect();
            let (a, al, ah) = mean_ci(&abs);
            let (m, ml, mh) = mean_ci(&g);
            let _ = writeln!(
                s,
                "{},{},{:e},{:e},{:e},{:e},{:e},{:e},{}",
                v.name,
                rs[0].samples[i].t,
                a,
                al,
                ah,
                m,
                ml,
                mh,
                e.iter().sum::<f64>() / e.len() as f64
            );
        }
    }
    write_atomic(&out.join("summary.csv"), s.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ci_of_constant_is_a_point_and_widens_with_spread() {
        assert_eq!(mean_ci(&[2.0, 2.0, 2.0]), (2.0, 2.0, 2.0));
        let (m, lo, hi) = mean_ci(&[1.0, 2.0, 3.0]);
        assert_eq!(m, 2.0);
        // s = 1, n = 3: half width 4.303 / sqrt(3)
        assert!((hi - m - 4.303 / 3f64.sqrt()).abs() < 1e-12 && (m - lo - (hi - m)).abs() < 1e-12);
    }
}
