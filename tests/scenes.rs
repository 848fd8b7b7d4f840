//! The paper's scenes, shortened where the full run is too slow for the test suite, against the figures'
//! claims; the command-line program end to end.

use std::path::{Path, PathBuf};
use std::process::Command;

use epithelium::scene::file::Scene;
use epithelium::scene::run::{run_scene, RunConfig, SceneResult};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scene(name: &str) -> Scene {
    Scene::load(&root().join("scenes").join(format!("{name}.toml"))).unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("epithelium-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(s: &Scene, out: &Path, realisations: u32, duration: f64) -> SceneResult {
    let cfg = RunConfig {
        out: out.to_path_buf(),
        realisations: Some(realisations),
        seed: None,
        duration: Some(duration),
        frames: false,
        progress: false,
        threads: 2,
        checkpoint_every: None,
        resume: false,
    };
    run_scene(s, &cfg).unwrap()
}

#[test]
fn shipped_scenes_parse() {
    let r = scene("relaxation");
    assert_eq!((r.size.nx, r.size.ny, r.size.nz, r.size.ng), (8, 10, 2, 1));
    assert_eq!(r.realisations, 20);
    assert_eq!(r.perturb, [0.25; 3]);
    let n = scene("renewing");
    let names: Vec<_> = n.variants.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["base", "deformable"]);
    assert_eq!(n.variants[0].params.beta, 0.0);
    assert_eq!(n.variants[1].params.beta, 4.0);
    let m = scene("migration");
    assert_eq!((m.size.nx, m.size.ny, m.size.nz, m.size.ng), (12, 14, 3, 1));
    assert!(m.variants.iter().any(|v| v.name == "fixed" && v.pin));
    assert!(m
        .variants
        .iter()
        .any(|v| v.name == "deformable" && !v.pin && v.z_anchor));
}

#[test]
fn relaxation_mean_curvature_falls_tenfold() {
    // 5 realisations, the first 0.5 h of the 2 h run (the full figure: the README's main command).
    let out = scratch("relaxation");
    let res = run(&scene("relaxation"), &out, 5, 0.5);
    let rs = res.of("relaxation");
    let mean_at =
        |i: usize| rs.iter().map(|r| r.samples[i].mean_abs_g).sum::<f64>() / rs.len() as f64;
    let last = rs[0].samples.len() - 1;
    let (start, end) = (mean_at(0), mean_at(last));
    eprintln!(
        "relaxation: mean |G| {start:.3e} -> {end:.3e} ({:.0}-fold) over 5 realisations",
        start / end
    );
    assert!(start > 0.3, "the perturbed sheet starts curved: {start}");
    assert!(
        end * 10.0 <= start,
        "mean |G| fell only from {start} to {end}"
    );
    // The sheet flattens: the epithelial z range shrinks in most realisations.
    let flatter = rs
        .iter()
        .filter(|r| r.samples[last].z_range < 0.6 * r.samples[0].z_range)
        .count();
    assert!(flatter >= 4, "only {flatter} of 5 realisations flattened");
    assert!(out.join("curvature.png").exists() && out.join("summary.csv").exists());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn same_seed_same_csv_bit_for_bit() {
    let s = scene("relaxation");
    let (a, b) = (scratch("det-a"), scratch("det-b"));
    run(&s, &a, 2, 0.05);
    run(&s, &b, 2, 0.05);
    for k in 0..2 {
        let f = format!("relaxation/r{k}.csv");
        assert_eq!(
            std::fs::read(a.join(&f)).unwrap(),
            std::fs::read(b.join(&f)).unwrap(),
            "{f}"
        );
    }
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

/// The renewing must-show on a shortened run (1 realisation, 14 h: the window 12-14 h of the paper's
/// 12-48 h; the full run: `cargo run --release -- run scenes/renewing.toml --out out/renewing`, whose
/// figures the README quotes). The scene takes the cell-cell edges and S^E from the cells-only
/// triangulation (`cell_triangulation`); with MODEL.md's one triangulation the deformable sheet tears
/// after ~1.5 h (see `cell_triangulation_closes_the_holes_of_the_all_node_surface`).
#[test]
fn renewing_deformable_stays_flatter_than_base_and_keeps_its_count() {
    let out = scratch("renewing");
    let s = scene("renewing");
    assert!(s
        .variants
        .iter()
        .all(|v| v.params.cell_triangulation == 1.0));
    let res = run(&s, &out, 1, 14.0);
    let mean = |v: &str| {
        let r = &res.of(v)[0];
        let w: Vec<f64> = r
            .samples
            .iter()
            .filter(|s| s.t >= 12.0)
            .map(|s| s.mean_abs_g)
            .collect();
        w.iter().sum::<f64>() / w.len() as f64
    };
    let (base, deformable) = (mean("base"), mean("deformable"));
    eprintln!("renewing 12-14 h: mean |G| base {base:.3e}, deformable {deformable:.3e}");
    assert!(
        deformable * 10.0 <= base,
        "deformable {deformable} not tenfold below base {base}"
    );
    // The count of living epithelial cells (not apoptotic): a dying cell is still epithelial for the
    // hour of its apoptosis, so the count with them runs up to ~1 h of divisions (~7) above the start.
    let r = &res.of("deformable")[0];
    let living = |s: &epithelium::scene::run::Sample| (s.states[0] + s.states[1]) as f64;
    let e0 = living(&r.samples[0]);
    let worst = r
        .samples
        .iter()
        .map(|s| (living(s) - e0).abs())
        .fold(0.0, f64::max);
    let all = r.samples.iter().map(|s| s.kinds[2]);
    eprintln!(
        "renewing 0-14 h: living epithelial cells within {worst} of {e0}; all epithelial {}..{}",
        all.clone().min().unwrap_or(0),
        all.max().unwrap_or(0)
    );
    assert!(
        worst <= 0.1 * e0,
        "the living epithelial count strayed by {worst} from {e0}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn command_line_run_writes_csv_vtk_and_figure() {
    let out = scratch("cli");
    let exe = env!("CARGO_BIN_EXE_epithelium");
    let o = Command::new(exe)
        .args([
            "run",
            root().join("scenes/relaxation.toml").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--realisations", "2", "--duration", "0.1", "--threads", "1"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("curvature.png"), "{stdout}");
    for f in [
        "curvature.png",
        "summary.csv",
        "relaxation/r0.csv",
        "relaxation/r1.csv",
        "relaxation/r0/frames.pvd",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let pvd = std::fs::read_to_string(out.join("relaxation/r0/frames.pvd")).unwrap();
    assert_eq!(
        pvd.matches("<DataSet").count(),
        3,
        "frames at 0, 0.05, 0.1 h: {pvd}"
    );
    let frame = std::fs::read_to_string(out.join("relaxation/r0/frames/frame_000000.vtu")).unwrap();
    for name in ["kind", "state", "id", "\"G\"", "\"A\""] {
        assert!(frame.contains(name), "frame lacks {name}");
    }
    let csv = std::fs::read_to_string(out.join("relaxation/r0.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + 11,
        "header and 11 samples at 0.01 h"
    );
    assert!(csv.starts_with("t,mean_G,mean_abs_G"));
    // Malformed input: a clear error naming the file and the key, exit status 2, nothing run.
    let bad = out.join("bad.toml");
    std::fs::write(
        &bad,
        "name = \"x\"\n[lattice]\nsize = [8, 9, 2, 1]\n[run]\nduration = 1.0\n",
    )
    .unwrap();
    let o = Command::new(exe)
        .args([
            "run",
            bad.to_str().unwrap(),
            "--out",
            out.join("b").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("lattice.size") && err.contains("`ny` = 9"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn resumed_run_continues_bit_for_bit() {
    // Uninterrupted 0.3 h against: 0.15 h with a checkpoint every 0.05 h, then --resume to 0.3 h.
    // The renewing rules are on so that the random stream, divisions and apoptosis are part of the state.
    let mut s = scene("renewing");
    s.variants.retain(|v| v.name == "deformable");
    s.sample_every = 0.01;
    let (a, b) = (scratch("ck-a"), scratch("ck-b"));
    let mut cfg = RunConfig {
        out: a.clone(),
        realisations: Some(1),
        seed: None,
        duration: Some(0.3),
        frames: false,
        progress: false,
        threads: 1,
        checkpoint_every: None,
        resume: false,
    };
    run_scene(&s, &cfg).unwrap();
    cfg.out = b.clone();
    cfg.duration = Some(0.15);
    cfg.checkpoint_every = Some(0.05);
    run_scene(&s, &cfg).unwrap();
    assert!(b.join("deformable/r0.ckpt").exists());
    cfg.duration = Some(0.3);
    cfg.resume = true;
    let res = run_scene(&s, &cfg).unwrap();
    assert!(
        res.realisations[0].samples[30].events.divisions > 0,
        "the window has divisions"
    );
    let f = "deformable/r0.csv";
    assert_eq!(
        std::fs::read_to_string(a.join(f)).unwrap(),
        std::fs::read_to_string(b.join(f)).unwrap()
    );
    // A corrupted checkpoint is refused with a clear message; nothing is overwritten.
    let ck = b.join("deformable/r0.ckpt");
    let mut bytes = std::fs::read(&ck).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xff;
    std::fs::write(&ck, &bytes).unwrap();
    let err = run_scene(&s, &cfg).unwrap_err().to_string();
    assert!(err.contains("r0.ckpt") && err.contains("checksum"), "{err}");
    assert_eq!(std::fs::read(&ck).unwrap(), bytes);
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn migration_measurements_resume_bit_for_bit() {
    // The migration scene's tracker state travels in the checkpoint: 1.2 h uninterrupted against 0.6 h
    // with checkpoints every 0.3 h, then --resume to 1.2 h. Measured from t = 0, so that the z histograms
    // and the per-cell speeds (kept after 1 h in a bin) are filled.
    let mut s = scene("migration");
    s.variants.retain(|v| v.name == "deformable");
    s.sample_every = 0.1;
    s.migration = Some(epithelium::scene::migration::MigrationConfig {
        from: 0.0,
        track_every: 0.05,
        speed_bin: 1.0,
    });
    let (a, b) = (scratch("mig-a"), scratch("mig-b"));
    let mut cfg = RunConfig {
        out: a.clone(),
        realisations: Some(1),
        seed: None,
        duration: Some(1.2),
        frames: false,
        progress: false,
        threads: 1,
        checkpoint_every: None,
        resume: false,
    };
    let whole = run_scene(&s, &cfg).unwrap();
    cfg.out = b.clone();
    cfg.duration = Some(0.6);
    cfg.checkpoint_every = Some(0.3);
    run_scene(&s, &cfg).unwrap();
    cfg.duration = Some(1.2);
    cfg.resume = true;
    let resumed = run_scene(&s, &cfg).unwrap();
    let (w, r) = (
        whole.realisations[0].migration.as_ref().unwrap(),
        resumed.realisations[0].migration.as_ref().unwrap(),
    );
    assert_eq!(w.samples, 12, "samples at 0.1, ..., 1.2 h (after `from`)");
    assert!(
        w.speeds.iter().map(|v| v.len()).sum::<usize>() > 100,
        "speeds of cells tracked >= 1 h in a bin"
    );
    assert_eq!(w, r);
    for f in [
        "deformable/r0.csv",
        "migration_summary.csv",
        "migration_speed.csv",
        "z_by_x.csv",
    ] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
    for f in ["z_distribution.png", "migration_speed.png"] {
        assert!(a.join(f).exists(), "{f}");
    }
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn command_line_variant_selects_the_variants_that_run() {
    let exe = env!("CARGO_BIN_EXE_epithelium");
    let scene = root().join("scenes/migration.toml");
    let out = scratch("cli-variant");
    let o = Command::new(exe)
        .args([
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args([
            "--variant",
            "fixed",
            "--duration",
            "0.02",
            "--threads",
            "1",
            "--no-frames",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("fixed/r0.csv").exists());
    assert!(!out.join("deformable").exists(), "the other variant ran");
    // An unknown name is refused before anything is written, naming the scene's variants.
    let out2 = scratch("cli-variant-bad");
    std::fs::remove_dir_all(&out2).unwrap();
    let o = Command::new(exe)
        .args([
            "run",
            scene.to_str().unwrap(),
            "--out",
            out2.to_str().unwrap(),
        ])
        .args(["--variant", "fixd"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("`--variant` = `fixd`") && err.contains("\"deformable\", \"fixed\""),
        "{err}"
    );
    assert!(!out2.exists(), "a refused run created its output folder");
}

/// The epithelium's profile across x: the largest difference between the mean z of the epithelial cells
/// of two 1 CD wide x bins.
fn epithelial_profile_range(m: &epithelium::Model) -> f64 {
    let t = m.tissue();
    let bins = t.periodic_box().lx.ceil() as usize;
    let (mut sum, mut count) = (vec![0.0; bins], vec![0usize; bins]);
    for (p, k) in t.positions().iter().zip(t.kinds()) {
        if *k == epithelium::Kind::Epithelial {
            let b = (p[0].floor() as usize).min(bins - 1);
            sum[b] += p[2];
            count[b] += 1;
        }
    }
    let means: Vec<f64> = (0..bins)
        .filter(|&b| count[b] > 0)
        .map(|b| sum[b] / count[b] as f64)
        .collect();
    let (lo, hi) = means
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &z| {
            (l.min(z), h.max(z))
        });
    hi - lo
}

/// `scenes/migration_supported.toml` (the deformable migration with the options `bending_closed_stars`
/// and `stroma_fixed`; README, "The paper's three experiments"), shortened to its first 10 h: its
/// epithelium stays flat across x (the bin means of z within 0.2 CD) and its stroma where it was,
/// where MODEL.md's deformable tissue (`scenes/migration.toml`) has
/// already arched over the proliferative region (0.63 CD; 0.4 asserted). The full 480 h run, its
/// migration times against the fixed variant's and its z distributions are in the README, by
/// `epithelium run scenes/migration_supported.toml`.
#[test]
fn supported_migration_stays_flat_where_the_model_arches() {
    use epithelium::scene::run::build_model;
    let s = scene("migration_supported");
    let v = s.variant("supported").unwrap();
    assert!(v.params.bending_closed_stars == 1.0 && v.params.stroma_fixed == 1.0 && !v.pin);
    let f = s.variant("fixed").unwrap();
    assert!(f.pin && f.params == scene("migration").variant("fixed").unwrap().params);
    let mut m = build_model(&s, v, s.seed).unwrap();
    let stroma = |m: &epithelium::Model| -> std::collections::BTreeMap<u64, [u64; 3]> {
        let t = m.tissue();
        (0..t.len())
            .filter(|&i| t.kinds()[i] == epithelium::Kind::Stromal)
            .map(|i| (t.ids()[i], t.positions()[i].map(f64::to_bits)))
            .collect()
    };
    let s0 = stroma(&m);
    m.step(10_000).unwrap();
    let range = epithelial_profile_range(&m);
    assert!(
        range < 0.2,
        "supported: epithelial z across x varies by {range} CD"
    );
    let e = m.events();
    assert!(e.divisions > 10 && e.apoptosis_onsets > 10, "{e:?}");
    assert_eq!(stroma(&m), s0, "the stroma does not move");
    let model = scene("migration");
    let d = model.variant("deformable").unwrap();
    let mut m = build_model(&model, d, model.seed).unwrap();
    m.step(10_000).unwrap();
    let arched = epithelial_profile_range(&m);
    assert!(
        arched > 0.4,
        "MODEL.md's deformable tissue: {arched} CD only"
    );
}

/// A realisation whose step fails leaves the time series it had sampled in `r{k}.partial.csv`, and the
/// error names that file; a later run that completes removes it (it is not that run's).
#[test]
fn a_failed_realisation_keeps_its_samples() {
    let mut s = scene("relaxation");
    s.sample_every = 0.001;
    s.variants[0].params.set("k", 1e5).unwrap();
    let out = scratch("partial");
    let cfg = RunConfig {
        out: out.clone(),
        realisations: Some(1),
        seed: None,
        duration: Some(0.01),
        frames: false,
        progress: false,
        threads: 1,
        checkpoint_every: None,
        resume: false,
    };
    let err = run_scene(&s, &cfg).unwrap_err().to_string();
    let partial = out.join("relaxation/r0.partial.csv");
    assert!(
        err.contains("r0.partial.csv") && err.contains("would move"),
        "{err}"
    );
    let text = std::fs::read_to_string(&partial).unwrap();
    let mut lines = text.lines();
    assert!(lines.next().unwrap().starts_with("t,mean_G,"));
    assert_eq!(lines.next().unwrap().split(',').next(), Some("0"));
    assert!(!out.join("relaxation/r0.csv").exists());
    // The paper's stiffness: the run completes, and the stale partial series is gone.
    s.variants[0].params.set("k", 20.0).unwrap();
    run_scene(&s, &cfg).unwrap();
    assert!(out.join("relaxation/r0.csv").exists() && !partial.exists());
    let _ = std::fs::remove_dir_all(&out);
}
