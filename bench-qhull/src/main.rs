//! Construction time of epithelium's exact periodic Delaunay triangulation against Qhull's (the `qhull`
//! crate 0.4.1) on the same uniform random points in `[0,L)^2 x [0,L/4)`, one point per unit volume, as
//! `epi-bench` draws them (ChaCha8 seeded with the point count).
//!
//! ```text
//! cd bench-qhull && cargo run --release -j1
//! ```
//! Qhull is built with the typed setters (MODEL.md, "Independent triangulators"): `delaunay`,
//! `project_delaunay`, `at_infinity`, `triangulate`, `keep_coplanar`, no axis scaling (`Qh::new_delaunay`
//! rescales the last axis, `Qbb`, and returns a different triangulation on a flat box), and without the
//! temporary file per build (stderr not captured). Qhull is not periodic: it is timed on the points alone
//! and on the points with their eight xy images (3 x 3 copies, a superset of the image cloud a periodic
//! build needs). Tetrahedra are Qhull's lower-Delaunay simplices; the periodic triangulation's count is of
//! the periodic (xy) and gap-closed (z) triangulation, so the counts are not comparable one to one.

use std::time::Instant;

use epithelium::delaunay::PeriodicDelaunay;
use epithelium::{PeriodicBox, Vec3};
use qhull::{Qh, QhBuilder};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The `epi-bench` points: `n` uniform in `[0,L)^2 x [0,L/4)`, `L = (4n)^(1/3)`.
fn points(n: usize) -> (Vec<Vec3>, f64) {
    let l = (4.0 * n as f64).cbrt();
    let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
    let p = (0..n)
        .map(|_| {
            [
                rng.random_range(0.0..l),
                rng.random_range(0.0..l),
                rng.random_range(0.0..l / 4.0),
            ]
        })
        .collect();
    (p, l)
}

/// Qhull's Delaunay tetrahedralisation of `coords` (flat xyz) with MODEL.md's typed setters.
fn qhull_typed(coords: &mut [f64]) -> Result<Qh<'_>, String> {
    QhBuilder::default()
        .capture_stderr(false)
        .delaunay(true)
        .project_delaunay(true)
        .at_infinity(true)
        .triangulate(true)
        .keep_coplanar(true)
        .build(3, coords)
        .map_err(|e| e.to_string())
}

/// Qhull's Delaunay tetrahedralisation of `pts`; returns the number of tetrahedra.
fn qhull_delaunay(pts: &[Vec3]) -> Result<usize, String> {
    let mut coords: Vec<f64> = pts.iter().flatten().copied().collect();
    let qh = qhull_typed(&mut coords)?;
    Ok(qh
        .simplices()
        .filter(|f| !f.is_sentinel() && !f.upper_delaunay())
        .count())
}

/// Centre and radius of the sphere through four points (floating point; only used to select tetrahedra
/// far from the slab's z faces, where both triangulations must agree).
fn circumsphere(p: [Vec3; 4]) -> ([f64; 3], f64) {
    let d = |k: usize| [p[k][0] - p[0][0], p[k][1] - p[0][1], p[k][2] - p[0][2]];
    let (a, b, c) = (d(1), d(2), d(3));
    let n2 = |v: Vec3| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    let cross = |u: Vec3, v: Vec3| {
        [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ]
    };
    let (bc, ca, ab) = (cross(b, c), cross(c, a), cross(a, b));
    let det = 2.0 * (a[0] * bc[0] + a[1] * bc[1] + a[2] * bc[2]);
    let x: Vec3 = std::array::from_fn(|k| (n2(a) * bc[k] + n2(b) * ca[k] + n2(c) * ab[k]) / det);
    (
        [p[0][0] + x[0], p[0][1] + x[1], p[0][2] + x[2]],
        n2(x).sqrt(),
    )
}

/// A tetrahedron as its four `(node, ox, oy)`, sorted, in the frame where its circumcentre lies in the
/// fundamental cell; `None` unless its circumsphere lies strictly inside the slab's z range (then it is
/// Delaunay for the xy-periodic point set whether or not z is closed, so both triangulations have it).
type Key = [(usize, i64, i64); 4];
fn interior_key(
    v: [(usize, i64, i64); 4],
    pts: &[Vec3],
    l: f64,
    (z0, z1): (f64, f64),
) -> Option<Key> {
    let pos = v.map(|(k, ox, oy)| {
        [
            pts[k][0] + ox as f64 * l,
            pts[k][1] + oy as f64 * l,
            pts[k][2],
        ]
    });
    let (c, r) = circumsphere(pos);
    let margin = 1e-9 * l;
    if !(c[2] - r > z0 + margin && c[2] + r < z1 - margin) {
        return None;
    }
    let (sx, sy) = ((c[0] / l).floor() as i64, (c[1] / l).floor() as i64);
    let mut key = v.map(|(k, ox, oy)| (k, ox - sx, oy - sy));
    key.sort();
    Some(key)
}

/// Checks that the exact periodic triangulation and Qhull's triangulation of the 3 x 3 image cloud have the
/// same tetrahedra wherever the z closure cannot matter (circumsphere inside the slab). Returns (common,
/// only in epithelium, only in Qhull).
fn cross_check(pts: &[Vec3], l: f64, images: &[Vec3]) -> Result<(usize, usize, usize), String> {
    use std::collections::HashSet;
    let n = pts.len();
    let zr = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[2]), b.max(p[2])));
    let d = PeriodicDelaunay::build(pts, PeriodicBox::new(l, l)).map_err(|e| e.to_string())?;
    let ours: HashSet<Key> = d
        .tetrahedra()
        .iter()
        .filter(|t| t.iter().all(|im| im.1[2] == 0))
        .filter_map(|t| {
            interior_key(
                t.map(|im| (im.0 as usize, im.1[0] as i64, im.1[1] as i64)),
                pts,
                l,
                zr,
            )
        })
        .collect();
    let mut coords: Vec<f64> = images.iter().flatten().copied().collect();
    let qh = qhull_typed(&mut coords)?;
    let mut theirs = HashSet::new();
    for f in qh
        .simplices()
        .filter(|f| !f.is_sentinel() && !f.upper_delaunay())
    {
        let vs = f.vertices().ok_or("a Qhull simplex without vertices")?;
        let ids: Vec<usize> = vs
            .iter()
            .map(|v| {
                v.point_id(&qh)
                    .map(|i| i as usize)
                    .map_err(|e| e.to_string())
            })
            .collect::<Result<_, _>>()?;
        let [a, b, c, e] = ids[..] else {
            return Err(format!("a Qhull simplex with {} vertices", ids.len()));
        };
        // Image block k / n: ox = block / 3 - 1, oy = block % 3 - 1 (the loop order of `run`).
        let v = [a, b, c, e].map(|k| (k % n, (k / n / 3) as i64 - 1, (k / n % 3) as i64 - 1));
        // Only the middle copy's tetrahedra (circumcentre in the fundamental cell): near the cloud's outer
        // edge Qhull triangulates a truncated set.
        let pos = v.map(|(k, ox, oy)| {
            [
                pts[k][0] + ox as f64 * l,
                pts[k][1] + oy as f64 * l,
                pts[k][2],
            ]
        });
        let (centre, _) = circumsphere(pos);
        if !((0.0..l).contains(&centre[0]) && (0.0..l).contains(&centre[1])) {
            continue;
        }
        if let Some(key) = interior_key(v, pts, l, zr) {
            theirs.insert(key);
        }
    }
    let common = ours.intersection(&theirs).count();
    Ok((common, ours.len() - common, theirs.len() - common))
}

/// The points and their eight xy images, block `3 (ox + 1) + (oy + 1)` holding offset `(ox, oy)` (the
/// order `cross_check` decodes).
fn image_cloud(pts: &[Vec3], l: f64) -> Vec<Vec3> {
    let mut images = Vec::with_capacity(9 * pts.len());
    for ox in -1..=1 {
        for oy in -1..=1 {
            images.extend(
                pts.iter()
                    .map(|p| [p[0] + ox as f64 * l, p[1] + oy as f64 * l, p[2]]),
            );
        }
    }
    images
}

/// Median wall time of `reps` runs of `f` (s) and its last result.
fn timed<T>(reps: usize, mut f: impl FnMut() -> Result<T, String>) -> Result<(f64, T), String> {
    let mut t = Vec::with_capacity(reps);
    let mut last = None;
    for _ in 0..reps {
        let s = Instant::now();
        last = Some(f()?);
        t.push(s.elapsed().as_secs_f64());
    }
    t.sort_by(|a, b| a.total_cmp(b));
    Ok((t[t.len() / 2], last.expect("reps >= 1")))
}

fn run() -> Result<(), String> {
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let profile = if cfg!(debug_assertions) {
        "debug"
    } else {
        "release"
    };
    println!(
        "bench-qhull: {cores} cores available, {profile} build; qhull crate 0.4.1 (typed setters)"
    );
    // MODEL.md's check: on a flat box the shipped `Qh::new_delaunay` (axis rescaling) gives a different
    // tetrahedralisation from the typed-setter build.
    let (p1, _) = points(1_000);
    let shipped = Qh::new_delaunay(p1.iter().copied())
        .map_err(|e| e.to_string())?
        .simplices()
        .filter(|f| !f.is_sentinel() && !f.upper_delaunay())
        .count();
    println!(
        "1000 random points: qhull typed setters {} tetrahedra, Qh::new_delaunay (rescaled) {shipped}",
        qhull_delaunay(&p1)?
    );
    // (points, repetitions, repetitions of the 9x image cloud)
    for (n, reps, reps_images) in [(10_000usize, 5usize, 3usize), (100_000, 3, 1)] {
        let (pts, l) = points(n);
        let images = image_cloud(&pts, l);
        let bx = PeriodicBox::new(l, l);
        let (te, tets_e) = timed(reps, || {
            PeriodicDelaunay::build(&pts, bx)
                .map(|d| d.tetrahedra().len())
                .map_err(|e| e.to_string())
        })?;
        let (tq, tets_q) = timed(reps, || qhull_delaunay(&pts))?;
        let (ti, tets_i) = timed(reps_images, || qhull_delaunay(&images))?;
        if n == 10_000 {
            let (common, ours, theirs) = cross_check(&pts, l, &images)?;
            println!(
                "{n} random points: tetrahedra with the circumsphere inside the slab: {common} in both, \
                 {ours} only in the periodic build, {theirs} only in Qhull's (points + images)"
            );
            if ours + theirs > 0 {
                return Err("the two triangulations disagree away from the slab's faces".into());
            }
        }
        println!("{n} random points, L = {l:.3} (median of {reps}; with images {reps_images}):");
        for (what, t, np, tets) in [
            (
                "epithelium PeriodicDelaunay::build (exact, periodic)",
                te,
                n,
                tets_e,
            ),
            ("qhull, the points", tq, n, tets_q),
            ("qhull, points + 8 xy images", ti, 9 * n, tets_i),
        ] {
            println!(
                "  {what:<52} {:>10.1} ms {:>10.0} points/s  {tets} tetrahedra",
                t * 1e3,
                np as f64 / t
            );
        }
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bench-qhull: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 3's independent check, run by `scripts/test.sh`: on random points in general position the
    /// periodic triangulation and Qhull's triangulation of the points with their images have exactly the
    /// same tetrahedra (hence the same edges) wherever the z closure cannot matter.
    #[test]
    fn periodic_tetrahedra_equal_qhull_away_from_the_slab_faces() {
        for n in [500usize, 3000] {
            let (pts, l) = points(n);
            let (common, ours, theirs) = cross_check(&pts, l, &image_cloud(&pts, l)).unwrap();
            eprintln!(
                "{n} points: {common} tetrahedra in both, {ours} only ours, {theirs} only Qhull's"
            );
            assert!(
                common >= n,
                "too few interior tetrahedra compared: {common}"
            );
            assert_eq!((ours, theirs), (0, 0));
        }
    }
}
