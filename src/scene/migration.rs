//! The measurements of the paper's third experiment (cell migration in a renewing tissue).
//!
//! With `x_c = W/2`, `h_P = proliferative_half_width` and `h_M = migratory_half_width` (MODEL.md's
//! regions), a [`Tracker`] follows every epithelial cell by its stable id, every `track_every` hours, and
//! records from `from` hours on (the paper discards the first 120 h to measure in homeostasis):
//!
//! - **z distributions**: at every sample after `from` (`run.sample_every`: hourly in the scene, so 360
//!   samples over 120-480 h as in the paper) the epithelial cells'
//!   `(x, z)` and `(y, z)` in 2D histograms of `XY_BIN` x `Z_BIN` bins (`z` within `Z_HALF` of the initial
//!   mean epithelial height `z_ref`; cells beyond are counted in `z_outside`). The paper's figures 7b, 7c.
//! - **migration times**: a cell *exits* the proliferative region at the first tracked time with
//!   `|x - x_c| > h_P` after one with `|x - x_c| <= h_P` (a cell that goes back in exits again later), and
//!   *arrives* at the first tracked time with `|x - x_c| > h_M` after its exit. Its migration time through
//!   the migratory region is `arrival - exit` (resolution `track_every`). Transits whose exit is before
//!   `from`, cells that never were in the proliferative region (the initial migratory cells) and cells that
//!   die on the way are not counted. The paper's figure 8a.
//! - **migration speed along x by region**: for each tracked interval from `x_0` to `x_1` (the minimal
//!   periodic displacement `dx`), the outward displacement `s dx` (away from the centre line, so both
//!   halves of the tissue add up) is credited to the `speed_bin`-wide x bin of `x_0`. The side
//!   `s = sgn(x - x_c)` is the cell's at its last tracked time in the proliferative region (at its first
//!   tracked time for a cell never in it), so a cell that crosses the periodic boundary `x = 0 = W`, where
//!   the two death regions meet, keeps its direction. A cell's
//!   speed in a bin is its summed outward displacement there over its summed time there (one value per cell
//!   and bin, kept when the cell spent at least `MIN_BIN_TIME` h there); the figure shows the mean over
//!   cells with its 95% interval of the mean (Student t). The paper's figure 8b.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::error::{Error, Result};
use crate::tissue::{Kind, Tissue};

/// Width (CD) of the x and y bins of the z distributions.
pub(crate) const XY_BIN: f64 = 0.25;
/// Height (CD) of the z bins of the z distributions.
pub(crate) const Z_BIN: f64 = 0.02;
/// The z distributions cover `z_ref +- Z_HALF` (CD).
pub(crate) const Z_HALF: f64 = 2.5;
/// A cell's speed in a bin is kept when it was tracked there for at least this long (h).
pub(crate) const MIN_BIN_TIME: f64 = 1.0;

/// What to measure, from the scene's `[measure.migration]` table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MigrationConfig {
    /// Start of the measured window (h).
    pub from: f64,
    /// Tracking interval (h); `run.sample_every` must be a multiple of it.
    pub track_every: f64,
    /// Width (CD) of the x bins of the speed profile.
    pub speed_bin: f64,
}

impl Default for MigrationConfig {
    fn default() -> Self {
        MigrationConfig {
            from: 120.0,
            track_every: 0.1,
            speed_bin: 1.0,
        }
    }
}

/// One cell's passage through the migratory region.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transit {
    pub id: u64,
    /// First tracked time outside the proliferative region.
    pub exit: f64,
    /// First tracked time in the death region after `exit`.
    pub arrival: f64,
}

impl Transit {
    /// The migration time `arrival - exit` (h).
    pub fn time(&self) -> f64 {
        self.arrival - self.exit
    }
}

/// Everything measured in one realisation.
#[derive(Clone, Debug, PartialEq)]
pub struct MigrationData {
    pub config: MigrationConfig,
    /// Box `(W, D)`, centre line `x_c`, region half widths `(h_P, h_M)`.
    pub lx: f64,
    pub ly: f64,
    pub x_c: f64,
    pub h_p: f64,
    pub h_m: f64,
    /// Centre of the z bins: the initial mean epithelial height.
    pub z_ref: f64,
    /// Bin counts along x, y and z.
    pub nx: usize,
    pub ny: usize,
    pub nz: usize,
    /// `zx[iz * nx + ix]`: samples of epithelial cells in x bin `ix`, z bin `iz`.
    pub zx: Vec<u64>,
    /// `zy[iz * ny + iy]`.
    pub zy: Vec<u64>,
    /// Samples with `|z - z_ref| > Z_HALF` (in neither histogram).
    pub z_outside: u64,
    /// Distribution samples taken (tissue snapshots).
    pub samples: u64,
    pub transits: Vec<Transit>,
    /// Per speed bin, one outward speed (CD/h) per cell.
    pub speeds: Vec<Vec<f64>>,
}

impl MigrationData {
    /// Lower z edge of z bin 0.
    pub fn z_lo(&self) -> f64 {
        self.z_ref - Z_HALF
    }

    /// The quantile `q` of the sampled epithelial z in x bins `[ix0, ix1)` (bin centres: resolution
    /// `Z_BIN`); NaN without samples.
    pub fn z_quantile(&self, ix0: usize, ix1: usize, q: f64) -> f64 {
        let mut col = vec![0u64; self.nz];
        for (iz, c) in col.iter_mut().enumerate() {
            for ix in ix0..ix1.min(self.nx) {
                *c += self.zx[iz * self.nx + ix];
            }
        }
        let total: u64 = col.iter().sum();
        if total == 0 {
            return f64::NAN;
        }
        let target = (q.clamp(0.0, 1.0) * (total - 1) as f64).round() as u64;
        let mut seen = 0u64;
        for (iz, c) in col.iter().enumerate() {
            seen += c;
            if seen > target {
                return self.z_lo() + (iz as f64 + 0.5) * Z_BIN;
            }
        }
        f64::NAN
    }

    /// Adds the histograms, transits and speeds of `o` (another realisation of the same geometry).
    pub fn merge(&mut self, o: &MigrationData) -> Result<()> {
        if (self.nx, self.ny, self.nz, self.speeds.len()) != (o.nx, o.ny, o.nz, o.speeds.len())
            || self.z_ref.to_bits() != o.z_ref.to_bits()
        {
            return Err(Error::invalid(
                "migration measurements of different geometries cannot be merged",
            ));
        }
        for (a, b) in self.zx.iter_mut().zip(&o.zx) {
            *a += b;
        }
        for (a, b) in self.zy.iter_mut().zip(&o.zy) {
            *a += b;
        }
        self.z_outside += o.z_outside;
        self.samples += o.samples;
        self.transits.extend_from_slice(&o.transits);
        for (a, b) in self.speeds.iter_mut().zip(&o.speeds) {
            a.extend_from_slice(b);
        }
        Ok(())
    }
}

#[derive(Clone, Debug, PartialEq)]
struct Track {
    x: f64,
    t: f64,
    exit: Option<f64>,
    /// Was in the proliferative region at its last tracked time.
    inside: bool,
    /// The side of the centre line it migrates to: +1 or -1.
    side: f64,
    done: bool,
    /// Per speed bin: summed outward displacement and summed time.
    acc: Vec<[f64; 2]>,
    seen: bool,
}

/// Follows the epithelial cells of one realisation (see the module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct Tracker {
    data: MigrationData,
    tracks: BTreeMap<u64, Track>,
}

fn bin_of(v: f64, width: f64, n: usize) -> usize {
    ((v / width).floor().max(0.0) as usize).min(n - 1)
}

impl Tracker {
    /// A tracker for `tissue` (its first observation is made here, at the tissue's time).
    pub fn new(cfg: MigrationConfig, tissue: &Tissue) -> Result<Tracker> {
        for (v, name) in [
            (cfg.track_every, "track_every"),
            (cfg.speed_bin, "speed_bin"),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(format!(
                    "[measure.migration]: key `{name}` = {v} must be finite and > 0"
                )));
            }
        }
        if !(cfg.from.is_finite() && cfg.from >= 0.0) {
            return Err(Error::invalid(format!(
                "[measure.migration]: key `from` = {} must be finite and >= 0",
                cfg.from
            )));
        }
        let b = tissue.periodic_box();
        let p = tissue.params();
        let (mut zsum, mut n) = (0.0, 0usize);
        for (k, r) in tissue.kinds().iter().zip(tissue.positions()) {
            if *k == Kind::Epithelial {
                zsum += r[2];
                n += 1;
            }
        }
        if n == 0 {
            return Err(Error::invalid(
                "migration measurements need epithelial cells: the tissue has none",
            ));
        }
        let nx = (b.lx / XY_BIN).ceil() as usize;
        let ny = (b.ly / XY_BIN).ceil() as usize;
        let nz = (2.0 * Z_HALF / Z_BIN).round() as usize;
        let nb = ((b.lx / cfg.speed_bin).ceil() as usize).max(1);
        let mut t = Tracker {
            data: MigrationData {
                config: cfg,
                lx: b.lx,
                ly: b.ly,
                x_c: b.lx / 2.0,
                h_p: p.proliferative_half_width,
                h_m: p.migratory_half_width,
                z_ref: zsum / n as f64,
                nx,
                ny,
                nz,
                zx: vec![0; nx * nz],
                zy: vec![0; ny * nz],
                z_outside: 0,
                samples: 0,
                transits: Vec::new(),
                speeds: vec![Vec::new(); nb],
            },
            tracks: BTreeMap::new(),
        };
        t.observe(tissue, false);
        Ok(t)
    }

    /// What has been measured so far (live cells' speeds not yet included: see [`Tracker::finish`]).
    pub fn data(&self) -> &MigrationData {
        &self.data
    }

    /// Observes the tissue at its current time; with `distribution`, also samples the z distributions
    /// (when the time is after `from`).
    pub fn observe(&mut self, tissue: &Tissue, distribution: bool) {
        let d = &mut self.data;
        let t = tissue.time();
        let nb = d.speeds.len();
        // Samples after `from`: hourly over 120-480 h gives the paper's 360 samples.
        let sample = distribution && t > d.config.from + 1e-9;
        if sample {
            d.samples += 1;
        }
        for tr in self.tracks.values_mut() {
            tr.seen = false;
        }
        for i in 0..tissue.len() {
            if tissue.kinds()[i] != Kind::Epithelial {
                continue;
            }
            let r = tissue.positions()[i];
            let x = r[0];
            if sample {
                let dz = r[2] - d.z_lo();
                if !(0.0..=2.0 * Z_HALF).contains(&dz) {
                    d.z_outside += 1;
                } else {
                    let iz = bin_of(dz, Z_BIN, d.nz);
                    d.zx[iz * d.nx + bin_of(x, XY_BIN, d.nx)] += 1;
                    d.zy[iz * d.ny + bin_of(r[1], XY_BIN, d.ny)] += 1;
                }
            }
            let off = (x - d.x_c).abs();
            let inside = off <= d.h_p;
            let id = tissue.ids()[i];
            match self.tracks.get_mut(&id) {
                None => {
                    self.tracks.insert(
                        id,
                        Track {
                            x,
                            t,
                            exit: None,
                            inside,
                            side: if x >= d.x_c { 1.0 } else { -1.0 },
                            done: false,
                            acc: vec![[0.0; 2]; nb],
                            seen: true,
                        },
                    );
                }
                Some(tr) => {
                    tr.seen = true;
                    if tr.t >= d.config.from - 1e-9 {
                        let mut dx = x - tr.x;
                        dx -= d.lx * (dx / d.lx).round();
                        let outward = tr.side * dx;
                        let a = &mut tr.acc[bin_of(tr.x, d.config.speed_bin, nb)];
                        a[0] += outward;
                        a[1] += t - tr.t;
                    }
                    if inside {
                        tr.exit = None;
                        tr.side = if x >= d.x_c { 1.0 } else { -1.0 };
                    } else if tr.inside {
                        tr.exit = Some(t);
                    }
                    if !tr.done && off > d.h_m {
                        if let Some(e) = tr.exit {
                            if e >= d.config.from - 1e-9 {
                                d.transits.push(Transit {
                                    id,
                                    exit: e,
                                    arrival: t,
                                });
                            }
                            tr.done = true;
                        }
                    }
                    tr.inside = inside;
                    tr.x = x;
                    tr.t = t;
                }
            }
        }
        // Cells gone since the last observation: their speeds are final.
        let speeds = &mut d.speeds;
        self.tracks.retain(|_, tr| {
            if !tr.seen {
                flush(&tr.acc, speeds);
            }
            tr.seen
        });
    }

    /// The measurements, with the speeds of the cells still alive.
    pub fn finish(mut self) -> MigrationData {
        for tr in self.tracks.values() {
            flush(&tr.acc, &mut self.data.speeds);
        }
        self.data
    }

    /// The tracker's full state as text (for checkpoints; every number in its shortest round-trip form).
    pub fn to_text(&self) -> String {
        let d = &self.data;
        let c = &d.config;
        let mut s = String::from("migration-tracker 1\n");
        let _ = writeln!(s, "{:e} {:e} {:e}", c.from, c.track_every, c.speed_bin);
        let _ = writeln!(
            s,
            "{:e} {:e} {:e} {:e} {:e} {:e}",
            d.lx, d.ly, d.x_c, d.h_p, d.h_m, d.z_ref
        );
        let _ = writeln!(
            s,
            "{} {} {} {} {} {}",
            d.nx,
            d.ny,
            d.nz,
            d.speeds.len(),
            d.z_outside,
            d.samples
        );
        for h in [&d.zx, &d.zy] {
            // Sparse: index:count of the non-empty bins.
            let cells: Vec<String> = h
                .iter()
                .enumerate()
                .filter(|(_, c)| **c > 0)
                .map(|(i, c)| format!("{i}:{c}"))
                .collect();
            let _ = writeln!(s, "{}", cells.join(" "));
        }
        let _ = writeln!(s, "{}", d.transits.len());
        for tr in &d.transits {
            let _ = writeln!(s, "{} {:e} {:e}", tr.id, tr.exit, tr.arrival);
        }
        for v in &d.speeds {
            let vs: Vec<String> = v.iter().map(|x| format!("{x:e}")).collect();
            let _ = writeln!(s, "{}", vs.join(" "));
        }
        let _ = writeln!(s, "{}", self.tracks.len());
        for (id, tr) in &self.tracks {
            let exit = tr.exit.map_or("-".to_string(), |e| format!("{e:e}"));
            let acc: Vec<String> = tr
                .acc
                .iter()
                .map(|a| format!("{:e} {:e}", a[0], a[1]))
                .collect();
            let _ = writeln!(
                s,
                "{id} {:e} {:e} {exit} {} {} {} {}",
                tr.x,
                tr.t,
                tr.inside as u8,
                (tr.side > 0.0) as u8,
                tr.done as u8,
                acc.join(" ")
            );
        }
        s
    }

    /// Reads what [`Tracker::to_text`] wrote.
    pub fn from_text(text: &str) -> Result<Tracker> {
        let bad = |what: &str| Error::Io(format!("migration tracker state: {what} is malformed"));
        let mut lines = text.lines();
        let mut line = |what: &str| lines.next().ok_or_else(|| bad(what));
        if line("header")? != "migration-tracker 1" {
            return Err(bad("header"));
        }
        fn nums<T: std::str::FromStr>(l: &str, n: usize, what: &str) -> Result<Vec<T>> {
            let v: Vec<T> = l
                .split_whitespace()
                .map(|w| w.parse::<T>())
                .collect::<std::result::Result<_, _>>()
                .map_err(|_| Error::Io(format!("migration tracker state: {what} is malformed")))?;
            if n != usize::MAX && v.len() != n {
                return Err(Error::Io(format!(
                    "migration tracker state: {what} is malformed"
                )));
            }
            Ok(v)
        }
        let c: Vec<f64> = nums(line("config")?, 3, "config")?;
        let g: Vec<f64> = nums(line("geometry")?, 6, "geometry")?;
        let n: Vec<u64> = nums(line("sizes")?, 6, "sizes")?;
        let (nx, ny, nz, nb) = (n[0] as usize, n[1] as usize, n[2] as usize, n[3] as usize);
        if nx.checked_mul(nz).map_or(true, |v| v > 1 << 24)
            || ny.checked_mul(nz).map_or(true, |v| v > 1 << 24)
            || nb == 0
            || nb > 1 << 16
        {
            return Err(bad("sizes"));
        }
        let mut hist = |len: usize, what: &str| -> Result<Vec<u64>> {
            let mut h = vec![0u64; len];
            for w in line(what)?.split_whitespace() {
                let (i, c) = w.split_once(':').ok_or_else(|| bad(what))?;
                let i: usize = i.parse().map_err(|_| bad(what))?;
                *h.get_mut(i).ok_or_else(|| bad(what))? = c.parse().map_err(|_| bad(what))?;
            }
            Ok(h)
        };
        let zx = hist(nx * nz, "zx")?;
        let zy = hist(ny * nz, "zy")?;
        let nt: Vec<usize> = nums(line("transit count")?, 1, "transit count")?;
        let mut transits = Vec::with_capacity(nt[0].min(1 << 20));
        for _ in 0..nt[0] {
            let l = line("transit")?;
            let f: Vec<&str> = l.split_whitespace().collect();
            if f.len() != 3 {
                return Err(bad("transit"));
            }
            transits.push(Transit {
                id: f[0].parse().map_err(|_| bad("transit"))?,
                exit: f[1].parse().map_err(|_| bad("transit"))?,
                arrival: f[2].parse().map_err(|_| bad("transit"))?,
            });
        }
        let mut speeds = Vec::with_capacity(nb);
        for _ in 0..nb {
            speeds.push(nums::<f64>(line("speeds")?, usize::MAX, "speeds")?);
        }
        let ntr: Vec<usize> = nums(line("track count")?, 1, "track count")?;
        let mut tracks = BTreeMap::new();
        for _ in 0..ntr[0] {
            let l = line("track")?;
            let f: Vec<&str> = l.split_whitespace().collect();
            if f.len() != 7 + 2 * nb {
                return Err(bad("track"));
            }
            let p = |w: &str| w.parse::<f64>().map_err(|_| bad("track"));
            let flag = |w: &str| match w {
                "0" => Ok(false),
                "1" => Ok(true),
                _ => Err(bad("track")),
            };
            let id: u64 = f[0].parse().map_err(|_| bad("track"))?;
            let acc = (0..nb)
                .map(|k| Ok([p(f[7 + 2 * k])?, p(f[8 + 2 * k])?]))
                .collect::<Result<Vec<_>>>()?;
            tracks.insert(
                id,
                Track {
                    x: p(f[1])?,
                    t: p(f[2])?,
                    exit: if f[3] == "-" { None } else { Some(p(f[3])?) },
                    inside: flag(f[4])?,
                    side: if flag(f[5])? { 1.0 } else { -1.0 },
                    done: flag(f[6])?,
                    acc,
                    seen: false,
                },
            );
        }
        Ok(Tracker {
            data: MigrationData {
                config: MigrationConfig {
                    from: c[0],
                    track_every: c[1],
                    speed_bin: c[2],
                },
                lx: g[0],
                ly: g[1],
                x_c: g[2],
                h_p: g[3],
                h_m: g[4],
                z_ref: g[5],
                nx,
                ny,
                nz,
                zx,
                zy,
                z_outside: n[4],
                samples: n[5],
                transits,
                speeds,
            },
            tracks,
        })
    }
}

fn flush(acc: &[[f64; 2]], speeds: &mut [Vec<f64>]) {
    for (k, a) in acc.iter().enumerate() {
        if a[1] >= MIN_BIN_TIME - 1e-9 {
            speeds[k].push(a[0] / a[1]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;

    /// A tissue of `n` epithelial cells (stromal below so that it is a valid tissue) on a 12 x 2 box.
    fn tissue(xs: &[f64]) -> Tissue {
        let mut pos = Vec::new();
        let mut kinds = Vec::new();
        for (k, &x) in xs.iter().enumerate() {
            pos.push([x, 0.5 + 0.01 * k as f64, 1.0]);
            kinds.push(Kind::Epithelial);
        }
        pos.push([6.0, 1.0, 0.0]);
        kinds.push(Kind::Stromal);
        Tissue::new(
            pos,
            kinds,
            crate::geometry::PeriodicBox { lx: 12.0, ly: 2.0 },
            Params::default(),
            1,
        )
        .unwrap()
    }

    fn move_to(t: &mut Tissue, xs: &[f64], dt_hours: f64) {
        let mut pos = t.positions().to_vec();
        for (k, &x) in xs.iter().enumerate() {
            pos[k][0] = x.rem_euclid(12.0);
        }
        t.set_positions(&pos).unwrap();
        t.advance(dt_hours, 1);
    }

    #[test]
    fn constant_speed_cells_give_their_transit_time_and_speed() {
        // Two cells start in the proliferative region (x_c = 6, h_P = 1.5, h_M = 5.5) and move outward
        // at 0.2 CD/h, one to the right, one to the left; the left one crosses the periodic boundary at
        // h = 27.5 and keeps its outward direction.
        let cfg = MigrationConfig {
            from: 0.0,
            track_every: 0.1,
            speed_bin: 1.0,
        };
        let mut t = tissue(&[6.5, 5.5]);
        let mut tr = Tracker::new(cfg, &t).unwrap();
        for k in 1..=300 {
            let h = 0.1 * k as f64;
            move_to(&mut t, &[6.5 + 0.2 * h, 5.5 - 0.2 * h], 0.1);
            tr.observe(&t, k % 10 == 0);
        }
        let d = tr.finish();
        assert_eq!(d.transits.len(), 2, "{:?}", d.transits);
        for tr in &d.transits {
            // Exit at |x - 6| > 1.5: 0.5 + 0.2 h > 1.5 first at h = 5.1; arrival |x - 6| > 5.5 at h = 25.1.
            assert!((tr.exit - 5.1).abs() < 1e-9, "{tr:?}");
            assert!((tr.time() - 20.0).abs() < 1e-9, "{tr:?}");
        }
        // Outward speed 0.2 CD/h in every bin either cell spent >= 1 h in.
        let mut n = 0;
        for v in d.speeds.iter().flatten() {
            assert!((v - 0.2).abs() < 1e-9, "{v}");
            n += 1;
        }
        assert!(n >= 10, "{n} speed values");
        // 30 hourly samples of two cells, all at z = z_ref.
        assert_eq!(d.samples, 30);
        assert_eq!(d.zx.iter().sum::<u64>(), 60);
        assert_eq!(d.z_outside, 0);
        assert!((d.z_quantile(0, d.nx, 0.5) - 1.0).abs() <= Z_BIN);
    }

    #[test]
    fn window_reentry_and_removal_are_respected() {
        let cfg = MigrationConfig {
            from: 2.0,
            track_every: 0.1,
            speed_bin: 1.0,
        };
        // Cell 0 exits before `from`: not counted. Cell 1 exits, goes back in, exits again after `from`:
        // counted from its last exit. Cell 2 starts in the migratory region: never counted.
        let mut t = tissue(&[7.4, 7.4, 9.0]);
        let mut tr = Tracker::new(cfg, &t).unwrap();
        let path = |h: f64| -> [f64; 3] {
            let c1 = if h < 1.0 {
                7.6
            } else if h < 3.0 {
                7.4
            } else {
                7.6 + (h - 3.0)
            };
            [7.6 + h, c1, 9.0 + h]
        };
        for k in 1..=100 {
            let h = 0.1 * k as f64;
            move_to(&mut t, &path(h), 0.1);
            tr.observe(&t, false);
        }
        let d = tr.finish();
        assert_eq!(d.transits.len(), 1, "{:?}", d.transits);
        assert!(
            (d.transits[0].exit - 3.0).abs() < 1e-9,
            "{:?}",
            d.transits[0]
        );
        // A cell removed on its way out is not counted, and its speeds are kept.
        let mut t = tissue(&[7.0, 7.0]);
        let mut tr = Tracker::new(cfg, &t).unwrap();
        for k in 1..=100 {
            let h = 0.1 * k as f64;
            if k == 80 {
                t.remove_nodes(&[false, true, false]);
            }
            let xs = [7.0 + 0.5 * h, 7.0 + 0.5 * h];
            let cells = t.len() - 1;
            move_to(&mut t, &xs[..cells], 0.1);
            tr.observe(&t, false);
        }
        let d = tr.finish();
        // Cell 0: exit at h = 1.1 (before `from` = 2): not counted; cell 1 removed at h = 8 before arriving
        // (|x - 6| > 5.5 at h = 9.1).
        assert!(d.transits.is_empty(), "{:?}", d.transits);
        assert_eq!(
            d.speeds
                .iter()
                .flatten()
                .filter(|v| (**v - 0.5).abs() < 1e-9)
                .count(),
            d.speeds.iter().flatten().count()
        );
        assert!(d.speeds.iter().flatten().count() >= 6);
        // The state round-trips through text exactly.
        let mut t2 = tissue(&[7.4, 7.4, 9.0]);
        let mut a = Tracker::new(cfg, &t2).unwrap();
        for k in 1..=50 {
            move_to(&mut t2, &path(0.1 * k as f64), 0.1);
            a.observe(&t2, k % 10 == 0);
        }
        let b = Tracker::from_text(&a.to_text()).unwrap();
        assert_eq!(b.to_text(), a.to_text());
        assert_eq!(b.data(), a.data());
        assert!(Tracker::from_text("migration-tracker 1\n1 2\n").is_err());
        assert!(Tracker::from_text(&a.to_text().replace(" 1\n", " x\n")).is_err());
    }

    #[test]
    fn refuses_bad_configuration() {
        let t = tissue(&[6.0]);
        for cfg in [
            MigrationConfig {
                track_every: 0.0,
                ..Default::default()
            },
            MigrationConfig {
                speed_bin: f64::NAN,
                ..Default::default()
            },
            MigrationConfig {
                from: -1.0,
                ..Default::default()
            },
        ] {
            assert!(Tracker::new(cfg, &t).is_err(), "{cfg:?}");
        }
    }
}
