//! Crash safety of checkpoints (issue 9): a child `epithelium run` that checkpoints every 10 steps is
//! killed in the middle of writing a checkpoint, at many points; the checkpoint on disk must still be the
//! last good one, load, and resume to exactly (byte for byte) the time series of an uninterrupted run.
//!
//! Two kinds of crash: (1) deterministic, inside the writer: `EPITHELIUM_TEST_CRASH_WRITE=n:k` makes the
//! n-th atomic write stop after k bytes of its temporary file and abort the process; (2) SIGKILL from the
//! parent after varying delays, wherever the child happens to be.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use epithelium::io::vtk::CRASH_WRITE_ENV;
use epithelium::Model;

const SCENE: &str = r#"
name = "crash"
[lattice]
size = [4, 4, 2, 1]
perturb = [0.1, 0.1, 0.1]
[run]
duration = 0.15
realisations = 1
seed = 3
sample_every = 0.01
[params]
# No bending: this tiny, fast-cycling tissue opens holes in S^E (README, Known problems), where the
# bending force throws a node 2.3 CD in one step, which the step's displacement bound refuses. The
# test is about checkpoints, not that physics.
beta = 0.0
cycle_min = 0.05
cycle_max = 0.1
min_death_age = 0.02
apoptosis_duration = 0.03
[turnover]
proliferation = "all"
renewal = true
anoikis = true
"#;

/// Steps between checkpoints (`--checkpoint-every 0.01` h at dt = 0.001 h).
const EVERY: u64 = 10;

fn scratch(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let d = exe
        .parent()
        .unwrap()
        .parent()
        .unwrap()
        .join("crash-tests")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn command(scene: &Path, out: &Path, resume: bool) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_epithelium"));
    c.arg("run")
        .arg(scene)
        .arg("--out")
        .arg(out)
        .args([
            "--no-frames",
            "--threads",
            "1",
            "--checkpoint-every",
            "0.01",
        ])
        .env_remove(CRASH_WRITE_ENV)
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    if resume {
        c.arg("--resume");
    }
    c
}

/// The step count of the checkpoint at `path`, which must load.
fn checkpoint_steps(path: &Path) -> u64 {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (m, _) = Model::restore(&bytes).unwrap_or_else(|e| {
        panic!(
            "{}: the checkpoint left by the crash does not load: {e}",
            path.display()
        )
    });
    m.tissue().steps()
}

fn setup(name: &str) -> (PathBuf, PathBuf, String, Duration) {
    let dir = scratch(name);
    let scene = dir.join("crash.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let reference = dir.join("reference");
    let start = Instant::now();
    let st = command(&scene, &reference, false).status().unwrap();
    let took = start.elapsed();
    assert!(st.success(), "the uninterrupted run failed");
    let csv = std::fs::read_to_string(reference.join("crash/r0.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 16, "header and 16 samples");
    (dir, scene, csv, took)
}

/// The time series without its last two columns, `rebuilds` and `repairs`: how the triangulation was
/// maintained (moves repaired by flips; changes the incremental path refused and rebuilt). Those counts
/// depend on the triangulation's internal state (the positions it last moved from, the order of its
/// tetrahedra), which a checkpoint does not hold (a restore rebuilds it from the current positions,
/// giving the same tetrahedra), so a resumed run can count one more or fewer while every position,
/// force and event is identical. Found by this test; see the README's "Known problems".
fn without_repairs(csv: &str) -> String {
    csv.lines()
        .map(|l| {
            let l = l.rsplit_once(',').map_or(l, |(head, _)| head);
            l.rsplit_once(',').map_or(l, |(head, _)| head)
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Resumes the run in `out` and checks its time series equals the uninterrupted one, byte for byte in
/// every column but `rebuilds` and `repairs`.
fn resume_and_compare(scene: &Path, out: &Path, reference: &str, what: &str) {
    let st = command(scene, out, true).status().unwrap();
    assert!(st.success(), "{what}: the resumed run failed");
    let csv = std::fs::read_to_string(out.join("crash/r0.csv")).unwrap();
    assert!(reference
        .lines()
        .next()
        .unwrap()
        .ends_with(",rebuilds,repairs"));
    assert_eq!(csv.lines().count(), reference.lines().count(), "{what}");
    assert!(
        without_repairs(&csv) == without_repairs(reference),
        "{what}: the resumed time series differs from the uninterrupted one"
    );
}

#[test]
fn a_crash_inside_the_checkpoint_writer_leaves_the_last_good_one() {
    let (dir, scene, reference, _) = setup("writer");
    // (n, k): the n-th checkpoint dies after k bytes of its temporary file; k = u32::MAX writes it all
    // (synced) and dies just before the rename.
    let points: [(u64, usize); 7] = [
        (2, 0),
        (2, 1),
        (3, 12),
        (5, 100),
        (8, 3000),
        (11, 6000),
        (13, u32::MAX as usize),
    ];
    for (n, k) in points {
        let what = format!("crash in checkpoint {n} after {k} bytes");
        let out = dir.join(format!("w{n}_{k}"));
        let st = command(&scene, &out, false)
            .env(CRASH_WRITE_ENV, format!("{n}:{k}"))
            .status()
            .unwrap();
        assert!(!st.success(), "{what}: the child should have crashed");
        let ckpt = out.join("crash/r0.ckpt");
        assert_eq!(
            checkpoint_steps(&ckpt),
            (n - 1) * EVERY,
            "{what}: the file on disk is checkpoint {}",
            n - 1
        );
        let tmp = out.join("crash/r0.ckpt.tmp");
        let partial = std::fs::metadata(&tmp)
            .map(|m| m.len() as usize)
            .unwrap_or(0);
        let full = std::fs::metadata(&ckpt).unwrap().len() as usize;
        assert!(
            partial <= k,
            "{what}: {partial} bytes in the temporary file"
        );
        assert!(
            !out.join("crash/r0.csv").exists(),
            "{what}: the run did not finish"
        );
        if k >= full * 2 {
            assert_eq!(
                checkpoint_steps(&tmp),
                n * EVERY,
                "{what}: the complete temporary file is the next checkpoint"
            );
        }
        resume_and_compare(&scene, &out, &reference, &what);
    }
}

#[test]
fn sigkill_at_varying_times_leaves_a_loadable_checkpoint() {
    let (dir, scene, reference, first) = setup("sigkill");
    // The first run also paid for loading the binary from disk; a second one times the runs the
    // kills interrupt (on a noisy machine the first could be twice as long, and kills timed from it
    // landed after the killed runs had finished).
    let start = Instant::now();
    let st = command(&scene, &dir.join("warm"), false).status().unwrap();
    assert!(st.success(), "the second uninterrupted run failed");
    let took = start.elapsed().min(first);
    let mut killed_with_checkpoint = 0;
    let mut attempts = 0;
    // Six kills with delays spread over the run; if fewer than two of them landed after a checkpoint
    // and before the end, six more at 0.6 of those delays (every kill is checked all the same).
    for i in 0..12u32 {
        if i == 6 && killed_with_checkpoint >= 2 {
            break;
        }
        attempts += 1;
        let scale = if i < 6 { 1.0 } else { 0.6 };
        // Delays spread over the run (process start included), with a per-attempt offset.
        let j = i % 6;
        let delay = took.mul_f64(scale * (0.15 + 0.13 * j as f64 + 0.02 * (j % 3) as f64));
        let out = dir.join(format!("k{i}"));
        let mut child = command(&scene, &out, false).spawn().unwrap();
        std::thread::sleep(delay);
        let _ = child.kill(); // SIGKILL
        let st = child.wait().unwrap();
        let what = format!("SIGKILL after {delay:?} (exit {st:?})");
        let ckpt = out.join("crash/r0.ckpt");
        if ckpt.exists() {
            let steps = checkpoint_steps(&ckpt);
            assert!(
                steps % EVERY == 0 && steps > 0 && steps < 150,
                "{what}: step {steps}"
            );
            if !st.success() {
                killed_with_checkpoint += 1;
            }
        }
        resume_and_compare(&scene, &out, &reference, &what);
    }
    assert!(
        killed_with_checkpoint >= 2,
        "only {killed_with_checkpoint} of {attempts} kills landed after a checkpoint: the run is too fast for the delays"
    );
}
