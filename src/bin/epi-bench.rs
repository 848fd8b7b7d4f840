//! The benchmark program (release mode; not a test): force evaluation, triangulation construction, the
//! step, and one relaxation realisation, through the public engine API.
//!
//! ```text
//! cargo run --release -j1 --bin epi-bench [-- [--quick] [--only SECTION]]
//! ```
//! `--only` runs one section: `forces`, `triangulation`, `step`, `host` (the host-owned mode against
//! `Model::step`), `relaxation`, `scale` (flat sheets from 10^2 to 10^6 nodes: cost per node-step by stage,
//! memory per node), `memory` (what the 10^5-node sheet's model keeps on the heap, array by array) or
//! `scenes` (the paper's whole scenes, ~20 minutes: only with `--only scenes`).
//! Default run: under about 3 minutes on one core; `--quick` is a 20 s smoke run (fewer repetitions and
//! steps, a shorter relaxation, 10^4 instead of 10^5 nodes for the sheet and the random points). Times are medians of repeated runs unless a line says otherwise.

use std::process::ExitCode;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use epithelium::connectivity::Connectivity;
use epithelium::delaunay::{Options, PeriodicDelaunay, UpdateOutcome};
use epithelium::forces::bending::bending_forces;
use epithelium::forces::spring::spring_forces;
use epithelium::forces::spring_plan::{RestLengths, SpringPlan};
use epithelium::host::{ForceField, HostNodes};
use epithelium::mechanics::{bending_params, spring_params};
use epithelium::scene::file::Scene;
use epithelium::scene::lattice::lattice_nodes;
use epithelium::scene::run::{build_model, run_realisation, sample};
use epithelium::{new_lattice, Kind, LatticeSize, Model, Params, PeriodicBox, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const USAGE: &str = "usage: epi-bench [--quick] [--only forces|triangulation|step|host|relaxation|scale|memory|scenes]";

/// The sections, in the order of a full run.
const SECTIONS: [&str; 8] = [
    "forces",
    "triangulation",
    "step",
    "host",
    "relaxation",
    "scale",
    "memory",
    "scenes",
];

/// The relaxation scene shipped with the project (the paper's first experiment).
const RELAXATION: &str = include_str!("../../scenes/relaxation.toml");
const MIGRATION: &str = include_str!("../../scenes/migration.toml");

/// Repetition budget of one run.
struct Budget {
    /// Target wall time of one repeated measurement (s).
    target: f64,
    /// Steps of the per-step measurement.
    steps: usize,
    /// Steps between the per-step measurement's two regimes.
    settle: usize,
    /// Duration of the relaxation realisation (h).
    relax_hours: f64,
    /// Include the 10^5-node cases (the sheet's forces, the random triangulation).
    large: bool,
}

fn size(nx: u32, ny: u32, nz: u32, ng: u32) -> LatticeSize {
    LatticeSize { nx, ny, nz, ng }
}

fn fmt_size(s: &LatticeSize) -> String {
    format!("[{},{},{},{}]", s.nx, s.ny, s.nz, s.ng)
}

/// Quantile `q` of `x` (sorted in place), by the nearest rank.
fn quantile(x: &mut [f64], q: f64) -> f64 {
    x.sort_by(|a, b| a.total_cmp(b));
    let k = ((q * x.len() as f64).ceil() as usize).clamp(1, x.len());
    x[k - 1]
}

/// Runs `f` repeatedly (at least 3 times, about `target` seconds in all, at most 10^5 times) and returns
/// the median time of one call (s) and the number of calls.
fn median_time(target: f64, mut f: impl FnMut()) -> (f64, usize) {
    let t0 = Instant::now();
    f();
    let once = t0.elapsed().as_secs_f64().max(1e-7);
    let reps = ((target / once) as usize).clamp(3, 100_000);
    let mut t = Vec::with_capacity(reps);
    for _ in 0..reps {
        let s = Instant::now();
        f();
        t.push(s.elapsed().as_secs_f64());
    }
    (quantile(&mut t, 0.5), reps)
}

fn us(s: f64) -> String {
    format!("{:.1} us", s * 1e6)
}

/// `  what   median ...  p90 ...` of a set of timings (the step and host sections).
fn median_p90_line(what: &str, x: &mut [f64]) -> String {
    let (med, p90) = (quantile(x, 0.5), quantile(x, 0.9));
    format!("  {what:<24} median {:>10}  p90 {:>10}", us(med), us(p90))
}

/// Today's UTC date and time from the system clock (civil calendar from days since 1970).
fn utc_now() -> String {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02} UTC",
        rem / 3600,
        rem % 3600 / 60
    )
}

/// Force evaluation on a perturbed lattice: springs alone (the kernel `spring_forces`, which validates
/// and sorts on every call, and the `SpringPlan` that `Model::forces` keeps per connectivity; the remake
/// of that plan, what a change of the connectivity costs it), bending alone (the kernel), and both (`Model::forces`, which also picks the rest lengths and checks finiteness).
fn bench_forces(s: LatticeSize, b: &Budget) -> Result<(), String> {
    let t0 = Instant::now();
    let t = new_lattice(s, [0.1; 3], Params::default(), 1).map_err(|e| e.to_string())?;
    let mut m = Model::new(t).map_err(|e| e.to_string())?;
    let setup = t0.elapsed().as_secs_f64();
    let n = m.len();
    let tissue = m.tissue().clone();
    let (pos, kinds, bx, p) = (
        tissue.positions(),
        tissue.kinds(),
        tissue.periodic_box(),
        tissue.params(),
    );
    let (edges, tris) = (m.edges().to_vec(), m.surface().to_vec());
    let rest = vec![p.rest_length; edges.len()];
    let (sp, bp) = (spring_params(p), bending_params(p));
    let mut f = vec![[0.0; 3]; n];
    let (mut g, mut area, mut coef) = (vec![0.0; n], vec![0.0; n], vec![[0.0; 2]; n]);
    let mut sink = 0.0;
    let mut err = None;
    let (tr, rr) = median_time(b.target, || {
        f.iter_mut().for_each(|x| *x = [0.0; 3]);
        match spring_forces(pos, &bx, kinds, &edges, &rest, &sp, &mut f) {
            Ok(e) => sink += e,
            Err(e) => err = Some(e.to_string()),
        }
    });
    // What Model::forces runs: the plan of the connectivity, made once per connectivity (remade in its
    // own buffers whenever a repair changes the edges: on most steps of a tissue with turnover).
    let mut plan = SpringPlan::new(kinds, &edges, &sp).map_err(|e| e.to_string())?;
    let (tp, rp) = median_time(b.target, || {
        if let Err(e) = plan.remake(kinds, &edges, &sp) {
            err = Some(e.to_string());
        }
    });
    let (ts, rs) = median_time(b.target, || {
        f.iter_mut().for_each(|x| *x = [0.0; 3]);
        match plan.forces(
            pos,
            &bx,
            &edges,
            RestLengths::Uniform(p.rest_length),
            &mut f,
        ) {
            Ok(e) => sink += e,
            Err(e) => err = Some(e.to_string()),
        }
    });
    let (tb, rb) = median_time(b.target, || {
        f.iter_mut().for_each(|x| *x = [0.0; 3]);
        match bending_forces(pos, &bx, &tris, &bp, &mut g, &mut area, &mut coef, &mut f) {
            Ok(e) => sink += e,
            Err(e) => err = Some(e.to_string()),
        }
    });
    let (tt, rt) = median_time(b.target, || match m.forces(&mut f) {
        Ok(e) => sink += e.spring + e.bending,
        Err(e) => err = Some(e.to_string()),
    });
    if let Some(e) = err {
        return Err(format!("force evaluation on {}: {e}", fmt_size(&s)));
    }
    println!(
        "forces {} perturbed 0.1: {n} nodes, {} edges, {} surface triangles (model built in {:.2} s)",
        fmt_size(&s),
        edges.len(),
        tris.len(),
        setup
    );
    for (what, t, r) in [
        ("springs, unplanned", tr, rr),
        ("spring plan remade", tp, rp),
        ("springs only", ts, rs),
        ("bending only", tb, rb),
        ("both (Model::forces)", tt, rt),
    ] {
        println!(
            "  {what:<22} {:>12} per call, {:>7.1} ns per node  (median of {r})",
            us(t),
            t * 1e9 / n as f64
        );
    }
    std::hint::black_box(sink);
    Ok(())
}

/// Construction rate of `PeriodicDelaunay::build` on `points` in the box `bx`.
fn bench_build(
    label: &str,
    points: &[Vec3],
    bx: PeriodicBox,
    opts: &Options,
    b: &Budget,
) -> Result<(), String> {
    let mut err = None;
    let mut tets = 0;
    let (t, r) = median_time(b.target, || {
        match PeriodicDelaunay::build_with(points, bx, opts) {
            Ok(d) => tets = d.tetrahedra().len(),
            Err(e) => err = Some(e.to_string()),
        }
    });
    if let Some(e) = err {
        return Err(format!("triangulation of {label}: {e}"));
    }
    println!(
        "  {label:<34} {:>7} points {:>10.3} ms {:>10.0} points/s  {tets} tetrahedra  (median of {r})",
        points.len(),
        t * 1e3,
        points.len() as f64 / t
    );
    Ok(())
}

fn bench_triangulation(b: &Budget) -> Result<(), String> {
    println!("triangulation: full construction, PeriodicDelaunay::build");
    let sizes: &[usize] = if b.large {
        &[1_000, 10_000, 100_000]
    } else {
        &[1_000, 10_000]
    };
    for &n in sizes {
        // One point per unit volume in [0, L)^2 x [0, L/4).
        let l = (4.0 * n as f64).cbrt();
        let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
        let pts: Vec<Vec3> = (0..n)
            .map(|_| {
                [
                    rng.random_range(0.0..l),
                    rng.random_range(0.0..l),
                    rng.random_range(0.0..l / 4.0),
                ]
            })
            .collect();
        let label = format!("uniform random, L = {l:.3}");
        bench_build(&label, &pts, PeriodicBox::new(l, l), &Options::default(), b)?;
    }
    let gap = Params::default().z_gap;
    for s in [size(8, 10, 2, 1), size(12, 14, 3, 1)] {
        let (pos, _, bx) = lattice_nodes(&s).map_err(|e| e.to_string())?;
        let label = format!("lattice {} (degenerate)", fmt_size(&s));
        bench_build(&label, &pos, bx, &Options { gap, lz: None }, b)?;
    }
    Ok(())
}

/// `Model::step(1)` on the migration lattice relaxing from a 0.1 perturbation, and its two stages timed
/// separately on the same states: the connectivity check/repair (`Connectivity::refresh` on a copy of the
/// model's connectivity) and the forces (`Model::forces`).
/// The step of the migration lattice relaxing from a 0.1 perturbation, in two regimes: the first
/// `b.steps` steps (the transient: the random perturbation relaxes at up to ~1 CD/h, the certificate is
/// renewed every ~25 steps), and `b.steps` steps after `b.settle` more (settled motion, the tissue
/// still relaxing). Each refresh is timed on a clone of the model's connectivity, beside a full rebuild
/// of it from the same positions (`Connectivity::build`).
fn bench_step(b: &Budget) -> Result<(), String> {
    let s = size(12, 14, 3, 1);
    let t = new_lattice(s, [0.1; 3], Params::default(), 1).map_err(|e| e.to_string())?;
    let mut m = Model::new(t).map_err(|e| e.to_string())?;
    let what = "perturbed 0.1, no turnover";
    step_regime(&mut m, b, &format!("{what}, the first steps"))?;
    m.step(b.settle as u64).map_err(|e| e.to_string())?;
    step_regime(&mut m, b, &format!("{what}, settled motion"))?;
    // The migration scene's deformable variant: turnover, the z anchor, and the cells' own
    // triangulation for the springs and S^E (refreshed too), after `2 settle` steps of its run.
    let scene = Scene::parse(MIGRATION, "scenes/migration.toml").map_err(|e| e.to_string())?;
    let v = scene
        .variant("deformable")
        .ok_or("scenes/migration.toml has no variant `deformable`")?;
    let mut m = build_model(&scene, v, scene.seed).map_err(|e| e.to_string())?;
    m.step(2 * b.settle as u64).map_err(|e| e.to_string())?;
    step_regime(
        &mut m,
        b,
        "scenes/migration.toml, variant deformable (turnover, cells' triangulation)",
    )
}

fn step_regime(m: &mut Model, b: &Budget, what: &str) -> Result<(), String> {
    let s = size(12, 14, 3, 1);
    let n = m.len();
    let from = m.tissue().time();
    let cs0 = m.connectivity().check_stats();
    let mut f = vec![[0.0; 3]; n];
    let (mut step, mut conn, mut force) = (Vec::new(), Vec::new(), Vec::new());
    let (mut kept, mut repaired, mut flips, mut rebuilt) = (0, 0, 0, 0);
    let (mut conn_kept, mut conn_repaired) = (Vec::new(), Vec::new());
    for _ in 0..b.steps {
        let mut c: Connectivity = m.connectivity().clone();
        let t0 = Instant::now();
        let outcome = c
            .refresh(m.tissue().positions(), m.tissue().kinds())
            .map_err(|e| e.to_string())?;
        let t1 = Instant::now();
        m.forces(&mut f).map_err(|e| e.to_string())?;
        let t2 = Instant::now();
        m.step(1).map_err(|e| e.to_string())?;
        let t3 = Instant::now();
        conn.push((t1 - t0).as_secs_f64());
        force.push((t2 - t1).as_secs_f64());
        step.push((t3 - t2).as_secs_f64());
        match outcome {
            UpdateOutcome::Kept => {
                kept += 1;
                conn_kept.push((t1 - t0).as_secs_f64());
            }
            UpdateOutcome::Repaired { flips: k } => {
                repaired += 1;
                flips += k;
                conn_repaired.push((t1 - t0).as_secs_f64());
            }
            UpdateOutcome::Rebuilt(_) => rebuilt += 1,
        }
    }
    let mut rebuild = Vec::new();
    for _ in 0..b.steps.div_ceil(20) {
        let t0 = Instant::now();
        let t = m.tissue();
        let mut c =
            Connectivity::build(t.positions(), t.kinds(), t.periodic_box(), t.params().z_gap)
                .map_err(|e| e.to_string())?;
        if m.connectivity().cell_triangulation() {
            c.set_cell_triangulation(true, t.positions(), t.kinds(), t.params().z_gap)
                .map_err(|e| e.to_string())?;
        }
        rebuild.push(t0.elapsed().as_secs_f64());
        std::hint::black_box(c);
    }
    println!(
        "step {} {what}: {n} nodes, {} steps of dt = {} h, t = {from:.1}-{:.1} h",
        fmt_size(&s),
        b.steps,
        m.tissue().params().dt,
        m.tissue().time()
    );
    for (what, x) in [
        ("Model::step(1)", &mut step),
        ("  connectivity refresh", &mut conn),
        ("    when kept", &mut conn_kept),
        ("    when repaired", &mut conn_repaired),
        ("  Model::forces", &mut force),
    ] {
        if x.is_empty() {
            continue;
        }
        println!("{}", median_p90_line(what, x));
    }
    let (conn_med, rebuild_med) = (quantile(&mut conn, 0.5), quantile(&mut rebuild, 0.5));
    println!(
        "  full rebuild             median {:>10}  ({} of them; {:.0}x the median refresh)",
        us(rebuild_med),
        rebuild.len(),
        rebuild_med / conn_med
    );
    println!(
        "  refresh outcomes: {kept} kept, {repaired} repaired ({flips} flips), {rebuilt} rebuilt"
    );
    let cs = m.connectivity().check_stats();
    println!(
        "  skin certificate: the model's {} checks tested {:.1}% of the predicates exactly, {} renewals \
         (and {} of the hot nodes only); {} looked at no tetrahedron, {} only at those of the nodes that \
         moved; {} moves halved",
        cs.checks - cs0.checks,
        100.0 * (cs.tested - cs0.tested) as f64 / (cs.total - cs0.total).max(1) as f64,
        cs.renewals - cs0.renewals,
        cs.partial_renewals - cs0.partial_renewals,
        cs.untouched - cs0.untouched,
        cs.local - cs0.local,
        cs.halved - cs0.halved
    );
    Ok(())
}

/// The host-owned mode on the migration lattice relaxing from a 0.1 perturbation: the host's forward Euler
/// loop calls `ForceField::compute` once per step (its own wrap into the box), beside `Model::step(1)` on
/// the same tissue, which follows the same trajectory bit for bit. Also: a second field fed the nodes in
/// reversed order every call (the reorder by id), and calls that insert one node and remove another
/// (a topology change: the connectivity is rebuilt today).
fn bench_host(b: &Budget) -> Result<(), String> {
    let s = size(12, 14, 3, 1);
    let t = new_lattice(s, [0.1; 3], Params::default(), 1).map_err(|e| e.to_string())?;
    let (bx, p) = (t.periodic_box(), *t.params());
    let mut m = Model::new(t.clone()).map_err(|e| e.to_string())?;
    let n = m.len();
    let err = |e: epithelium::Error| e.to_string();
    let mut field = ForceField::new(p, bx.lx, bx.ly).map_err(err)?;
    let mut reversed = ForceField::new(p, bx.lx, bx.ly).map_err(err)?;
    let (kinds, ids) = (t.kinds().to_vec(), t.ids().to_vec());
    let (rkinds, rids): (Vec<Kind>, Vec<u64>) = (
        kinds.iter().rev().copied().collect(),
        ids.iter().rev().copied().collect(),
    );
    let mut pos = t.positions().to_vec();
    let mut f = vec![[0.0; 3]; n];
    let mut fr = vec![[0.0; 3]; n];
    let h = p.dt / p.nu;
    // The first calls build the connectivity; they are not part of the per-step figures.
    let nodes = |pos: &'_ [Vec3]| -> (Vec<Vec3>, Vec<Vec3>) {
        (pos.to_vec(), pos.iter().rev().copied().collect())
    };
    let (p0, r0) = nodes(&pos);
    field
        .compute(
            HostNodes {
                pos: &p0,
                kinds: &kinds,
                ids: &ids,
            },
            &mut f,
        )
        .map_err(err)?;
    reversed
        .compute(
            HostNodes {
                pos: &r0,
                kinds: &rkinds,
                ids: &rids,
            },
            &mut fr,
        )
        .map_err(err)?;
    let (mut host, mut rev, mut step) = (Vec::new(), Vec::new(), Vec::new());
    let (mut flips, mut worst) = (0u64, 0.0f64);
    for k in 0..b.steps {
        if k > 0 {
            let t0 = Instant::now();
            field
                .compute(
                    HostNodes {
                        pos: &pos,
                        kinds: &kinds,
                        ids: &ids,
                    },
                    &mut f,
                )
                .map_err(err)?;
            host.push(t0.elapsed().as_secs_f64());
            flips += field.report().flips;
            let rp: Vec<Vec3> = pos.iter().rev().copied().collect();
            let t0 = Instant::now();
            reversed
                .compute(
                    HostNodes {
                        pos: &rp,
                        kinds: &rkinds,
                        ids: &rids,
                    },
                    &mut fr,
                )
                .map_err(err)?;
            rev.push(t0.elapsed().as_secs_f64());
        }
        // The host's forward Euler step with its wrap, as Model::step does it.
        for (r, v) in pos.iter_mut().zip(&f) {
            *r = bx
                .wrap([r[0] + h * v[0], r[1] + h * v[1], r[2] + h * v[2]])
                .0;
        }
        let t0 = Instant::now();
        m.step(1).map_err(err)?;
        step.push(t0.elapsed().as_secs_f64());
        for (a, c) in pos.iter().zip(m.tissue().positions()) {
            for d in 0..3 {
                worst = worst.max((a[d] - c[d]).abs());
            }
        }
    }
    // Topology changes: remove one node and insert a new id at its place, alternately.
    let mut topo = Vec::new();
    let mut topo_rebuilt = 0;
    let victim = n / 2;
    for k in 0..b.steps.clamp(3, 10) {
        let mut ids2 = ids.clone();
        ids2[victim] = 1_000_000 + k as u64;
        let mut ff = vec![[0.0; 3]; n];
        let t0 = Instant::now();
        field
            .compute(
                HostNodes {
                    pos: &pos,
                    kinds: &kinds,
                    ids: &ids2,
                },
                &mut ff,
            )
            .map_err(err)?;
        topo.push(t0.elapsed().as_secs_f64());
        let r = field.report();
        if (r.inserted, r.removed) != (1, 1) {
            return Err(format!("host mode: a topology change reported {r:?}"));
        }
        topo_rebuilt += r.rebuilt;
    }
    // What the host mode adds to a move: the copy of the connectivity that the refresh works on.
    let mut clone = Vec::new();
    for _ in 0..b.steps.min(50) {
        let t0 = Instant::now();
        let c = m.connectivity().clone();
        clone.push(t0.elapsed().as_secs_f64());
        std::hint::black_box(&c);
    }
    println!(
        "host mode {} perturbed 0.1, no turnover: {n} nodes, {} steps; the host's Euler loop vs \
         Model::step(1): max |r_host - r_model| = {worst:.1e}, {flips} flips",
        fmt_size(&s),
        b.steps
    );
    for (what, x) in [
        ("ForceField::compute", &mut host),
        ("  same, order reversed", &mut rev),
        ("Model::step(1)", &mut step),
        ("compute, 1 in 1 out", &mut topo),
        ("Connectivity clone", &mut clone),
    ] {
        println!("{}  ({} calls)", median_p90_line(what, x), x.len());
    }
    println!(
        "  of the {} topology changes, {topo_rebuilt} were rebuilt (the others followed incrementally)",
        topo.len()
    );
    Ok(())
}

/// One realisation of the relaxation scene (`scenes/relaxation.toml`: [8,10,2,1], perturbation 0.25),
/// sampled as the run command samples it, no frames.
fn bench_relaxation(b: &Budget) -> Result<(), String> {
    let scene = Scene::parse(RELAXATION, "scenes/relaxation.toml").map_err(|e| e.to_string())?;
    let v = &scene.variants[0];
    let t0 = Instant::now();
    let r = run_realisation(&scene, v, 0, scene.seed, b.relax_hours, None, None, |_| {})
        .map_err(|e| e.to_string())?;
    let wall = t0.elapsed().as_secs_f64();
    let (first, last) = (&r.samples[0], r.samples.last().unwrap_or(&r.samples[0]));
    let steps = (b.relax_hours / v.params.dt).round();
    println!(
        "relaxation {} perturbed 0.25, {} h ({steps} steps, one realisation, variant `{}`): {:.2} s wall, \
         {:.1} us per step; mean |G| {:.4e} -> {:.4e}; {} repairs, {} rebuilds",
        fmt_size(&scene.size),
        b.relax_hours,
        v.name,
        wall,
        wall * 1e6 / steps,
        first.mean_abs_g,
        last.mean_abs_g,
        last.events.repairs,
        last.events.rebuilds
    );
    Ok(())
}

/// The resident set size of this process (bytes; Linux `/proc/self/status`, else 0).
fn rss_bytes() -> u64 {
    status_bytes("VmRSS:")
}

/// A size field of `/proc/self/status` (`VmRSS:`, `VmHWM:` the peak resident size), in bytes; 0 where
/// there is none.
fn status_bytes(field: &str) -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with(field))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
        })
        .map_or(0, |kb| kb * 1024)
}

/// Flat sheets `[Nx, Ny, 3, 1]` (5 Nx Ny nodes) from ~10^2 to ~10^6 nodes, perturbed 0.1 (relaxing: the
/// transient of the step section, mean over the steps, renewals of the skin certificate included), no turnover:
/// the model built, 2 steps (the first makes the skin certificate), then steps 3-12 timed, split by stage
/// (`Model::step_times`), per node-step; the resident memory the model added, per node.
fn bench_scale(b: &Budget) -> Result<(), String> {
    let sizes: &[(u32, u32)] = if b.large {
        &[(4, 6), (14, 14), (44, 46), (140, 142), (448, 446)]
    } else {
        &[(4, 6), (14, 14), (44, 46)]
    };
    println!(
        "scale: flat sheets [Nx,Ny,3,1] perturbed {SCALE_PERTURBATION}, no turnover; per node-step (ns) \
         after 2 warm-up steps"
    );
    println!(
        "  {:<16} {:>8} {:>8} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9} {:>10} {:>10} {:>10}",
        "size",
        "nodes",
        "build s",
        "steps",
        "total",
        "connect",
        "forces",
        "integr",
        "events",
        "B/node",
        "peak",
        "heap"
    );
    for &(nx, ny) in sizes {
        // Each size in a process of its own (this program, `--scale-size NX NY`), so that its memory
        // is not what the sizes before left to the allocator; in this one where that fails.
        let child = std::env::current_exe().and_then(|exe| {
            std::process::Command::new(exe)
                .args(["--scale-size", &nx.to_string(), &ny.to_string()])
                .stderr(std::process::Stdio::inherit())
                .output()
        });
        match child {
            Ok(out) if out.status.success() => print!("{}", String::from_utf8_lossy(&out.stdout)),
            _ => {
                println!("  (the next size measured in this process: it could not start another)");
                scale_row(nx, ny)?;
            }
        }
    }
    println!(
        "  (total: wall time of Model::step per node-step; B/node: resident memory added by building and \
         stepping the model, per node, and peak: the most it reached (both include a fixed ~1.3-1.5 MB, \
         mostly the program's code pages first touched); heap: what the model keeps allocated, per node \
         (Model::heap_parts, --only memory); each size in a new process)"
    );
    Ok(())
}

/// The perturbation of the scale section's sheets, as the step section's transient: the exact lattice
/// is all ties and does not move.
const SCALE_PERTURBATION: f64 = 0.1;

/// One row of [`bench_scale`]: the sheet `[nx, ny, 3, 1]` built, stepped and measured in this process.
fn scale_row(nx: u32, ny: u32) -> Result<(), String> {
    let s = size(nx, ny, 3, 1);
    let rss0 = rss_bytes();
    let t0 = Instant::now();
    let t =
        new_lattice(s, [SCALE_PERTURBATION; 3], Params::default(), 1).map_err(|e| e.to_string())?;
    let mut m = Model::new(t).map_err(|e| e.to_string())?;
    let build = t0.elapsed().as_secs_f64();
    let n = m.len();
    // The same window at every size (steps 3-12 of the relaxation), so that the figures compare.
    let steps = 10;
    m.step(2).map_err(|e| e.to_string())?;
    let before = m.step_times();
    let t1 = Instant::now();
    m.step(steps).map_err(|e| e.to_string())?;
    let wall = t1.elapsed().as_secs_f64();
    let after = m.step_times();
    let rss = rss_bytes().saturating_sub(rss0);
    let peak = status_bytes("VmHWM:").saturating_sub(rss0);
    let heap = m.heap_parts().total();
    let per = |x: f64| x / (steps as f64 * n as f64) * 1e9;
    println!(
        "  {:<16} {:>8} {:>8.2} {:>6} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>10.0} {:>10.0} {:>10.1}",
        fmt_size(&s),
        n,
        build,
        steps,
        per(wall),
        per(after.connectivity - before.connectivity),
        per(after.forces - before.forces),
        per(after.integration - before.integration),
        per(after.events - before.events),
        rss as f64 / n as f64,
        peak as f64 / n as f64,
        heap as f64 / n as f64
    );
    Ok(())
}

/// What the model of the scale section's sheet (`[140,142,3,1]`, 99,400 nodes; `[44,46,3,1]` in the
/// smoke run) keeps on the heap after its 12 steps, array by array (`Model::heap_parts`: capacity times
/// element size), per node: where the memory per node of the scale section goes, but for the
/// allocator's overhead and a step's transients.
fn bench_memory(b: &Budget) -> Result<(), String> {
    let s = if b.large {
        size(140, 142, 3, 1)
    } else {
        size(44, 46, 3, 1)
    };
    let t =
        new_lattice(s, [SCALE_PERTURBATION; 3], Params::default(), 1).map_err(|e| e.to_string())?;
    let mut m = Model::new(t).map_err(|e| e.to_string())?;
    m.step(12).map_err(|e| e.to_string())?;
    let n = m.len() as f64;
    let heap = m.heap_parts();
    println!(
        "memory: the model of {} ({} nodes) after 12 steps, heap bytes per node by array",
        fmt_size(&s),
        m.len()
    );
    let mut parts: Vec<&(String, usize)> = heap.parts.iter().filter(|p| p.1 > 0).collect();
    parts.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    for (name, bytes) in parts {
        println!("  {:<32} {:>8.1}", name, *bytes as f64 / n);
    }
    println!("  {:<32} {:>8.1}", "total", heap.total() as f64 / n);
    Ok(())
}

const RENEWING: &str = include_str!("../../scenes/renewing.toml");

/// The whole scenes of the paper, one realisation each, as `epithelium run` steps them (sampled, no
/// frames), with the per-step split and the time of building the model (not in the wall): relaxation
/// 2 h, renewing 48 h (deformable), migration 480 h (fixed and deformable; a run that fails is reported
/// with the time it reached). Not in the default run (about 3 minutes on session 19's host, 20 on the
/// one before): `--only scenes`.
fn bench_scenes() -> Result<(), String> {
    for (text, path, variant) in [
        (RELAXATION, "scenes/relaxation.toml", None),
        (RENEWING, "scenes/renewing.toml", Some("deformable")),
        (MIGRATION, "scenes/migration.toml", Some("fixed")),
        (MIGRATION, "scenes/migration.toml", Some("deformable")),
    ] {
        let scene = Scene::parse(text, path).map_err(|e| e.to_string())?;
        let v = match variant {
            Some(name) => scene
                .variant(name)
                .ok_or(format!("{path} has no variant `{name}`"))?,
            None => &scene.variants[0],
        };
        let tb = Instant::now();
        let mut m = build_model(&scene, v, scene.seed).map_err(|e| e.to_string())?;
        let built = tb.elapsed().as_secs_f64();
        let dt = v.params.dt;
        let total = (scene.duration / dt).round() as u64;
        let t0 = Instant::now();
        // In blocks of 0.1 h, sampled as the run command samples them.
        let block = ((0.1 / dt).round() as u64).max(1);
        let mut done = 0;
        let mut failure = None;
        while done < total {
            let k = block.min(total - done);
            if let Err(e) = m.step(k) {
                failure = Some(e.to_string());
                break;
            }
            sample(&mut m).map_err(|e| e.to_string())?;
            done += k;
        }
        let wall = t0.elapsed().as_secs_f64();
        let st = m.step_times();
        let per = |x: f64| x / done.max(1) as f64 * 1e6;
        println!(
            "scene {path} variant `{}`: {} h of {} h in {wall:.2} s ({:.1} us per step: connectivity {:.1}, \
             forces {:.1}, integration {:.1}, events {:.1}; the model built before in {:.3} s); {} nodes at \
             the end, events {:?}",
            v.name,
            done as f64 * dt,
            scene.duration,
            per(wall),
            per(st.connectivity),
            per(st.forces),
            per(st.integration),
            per(st.events),
            built,
            m.len(),
            m.events()
        );
        if let Some(e) = failure {
            println!("  stopped: {e}");
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (mut quick, mut only) = (false, None);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--quick" => quick = true,
            "--only" => match it.next() {
                Some(sct) if SECTIONS.contains(&sct.as_str()) => only = Some(sct.clone()),
                other => {
                    eprintln!(
                        "epi-bench: `--only` needs one of {SECTIONS:?}, got {other:?}\n{USAGE}"
                    );
                    return ExitCode::from(2);
                }
            },
            // One row of the scale section, in a process of its own (see `bench_scale`).
            "--scale-size" => {
                let mut dim = || it.next().and_then(|v| v.parse::<u32>().ok());
                return match (dim(), dim()) {
                    (Some(nx), Some(ny)) => match scale_row(nx, ny) {
                        Ok(()) => ExitCode::SUCCESS,
                        Err(e) => {
                            eprintln!("epi-bench: scale row [{nx},{ny},3,1]: {e}");
                            ExitCode::FAILURE
                        }
                    },
                    _ => {
                        eprintln!("epi-bench: `--scale-size` needs NX NY\n{USAGE}");
                        ExitCode::from(2)
                    }
                };
            }
            "--help" | "-h" => {
                println!("{USAGE}");
                return ExitCode::SUCCESS;
            }
            _ => {
                eprintln!("epi-bench: unknown arguments {args:?}\n{USAGE}");
                return ExitCode::from(2);
            }
        }
    }
    let on = |sct: &str| only.as_deref().map_or(true, |o| o == sct);
    let b = if quick {
        Budget {
            target: 0.15,
            steps: 30,
            settle: 100,
            relax_hours: 0.2,
            large: false,
        }
    } else {
        Budget {
            target: 2.0,
            steps: 200,
            settle: 1000,
            relax_hours: 2.0,
            large: true,
        }
    };
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let profile = if cfg!(debug_assertions) {
        "debug"
    } else {
        "release"
    };
    // The machine may be shared: the load at the start says how much of it the run had.
    let load = std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| {
            s.split_whitespace()
                .next()
                .map(|l| format!(", load average {l} at start"))
        })
        .unwrap_or_default();
    println!(
        "epi-bench {}: {cores} cores available, {profile} build, {}{}{}{load}",
        env!("CARGO_PKG_VERSION"),
        utc_now(),
        if quick { ", --quick" } else { "" },
        only.as_deref()
            .map_or(String::new(), |o| format!(", --only {o}"))
    );
    let start = Instant::now();
    let run = || -> Result<(), String> {
        if on("forces") {
            bench_forces(size(12, 14, 3, 1), &b)?;
            // A flat sheet of 10^5 nodes (10^4 in the smoke run).
            if b.large {
                bench_forces(size(100, 200, 3, 1), &b)?;
            } else {
                bench_forces(size(50, 40, 3, 1), &b)?;
            }
        }
        if on("triangulation") {
            bench_triangulation(&b)?;
        }
        if on("step") {
            bench_step(&b)?;
        }
        if on("host") {
            bench_host(&b)?;
        }
        if on("relaxation") {
            bench_relaxation(&b)?;
        }
        if on("scale") {
            bench_scale(&b)?;
        }
        if on("memory") {
            bench_memory(&b)?;
        }
        // The whole scenes take ~20 minutes: only when asked for.
        if only.as_deref() == Some("scenes") {
            bench_scenes()?;
        }
        Ok(())
    };
    match run() {
        Ok(()) => {
            println!("total {:.1} s", start.elapsed().as_secs_f64());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("epi-bench: {e}");
            ExitCode::FAILURE
        }
    }
}
