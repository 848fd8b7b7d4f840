//! The time-stepping methods (issue 6): their orders on a smooth motion, the adaptive methods' controls,
//! a `dt` too large refused and undone, a failing stage undone, the exact lattice at rest, and the
//! chattering of a nearly flat sheet under `|G|^1.01`.

use epithelium::integrate::Method;
use epithelium::scene::run::sample;
use epithelium::{new_lattice, Error, LatticeSize, Model, Params, Vec3};

fn lattice(size: [u32; 4], perturb: [f64; 3], p: Params, seed: u64) -> Model {
    let s = LatticeSize {
        nx: size[0],
        ny: size[1],
        nz: size[2],
        ng: size[3],
    };
    Model::new(new_lattice(s, perturb, p, seed).unwrap()).unwrap()
}

fn with_dt(dt: f64) -> Params {
    Params {
        dt,
        ..Params::default()
    }
}

fn max_diff(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| (0..3).map(move |d| (x[d] - y[d]).abs()))
        .fold(0.0, f64::max)
}

const LAMBDA: f64 = 20.0; // 1/h
const OMEGA: f64 = 30.0; // rad/h
const AMP: f64 = 1.0; // CD/h
const Z0: f64 = 0.1; // CD

/// The exact lattice shifted up by `Z0`, pulled back by the user force `nu (-LAMBDA o + AMP cos(OMEGA t))`
/// on every node (o: the node's z offset): the model forces stay zero (a rigid translation), so every node
/// follows `o' = -LAMBDA o + AMP cos(OMEGA t)`, a smooth non-autonomous ODE with a closed-form solution.
fn smooth_motion(dt: f64, method: Method) -> Model {
    let mut m = lattice([6, 4, 2, 1], [0.0; 3], with_dt(dt), 1);
    let z0: Vec<f64> = m.tissue().positions().iter().map(|r| r[2]).collect();
    let shifted: Vec<Vec3> = m
        .tissue()
        .positions()
        .iter()
        .map(|r| [r[0], r[1], r[2] + Z0])
        .collect();
    m.set_positions(&shifted).unwrap();
    m.remesh().unwrap();
    let nu = m.tissue().params().nu;
    m.add_force(Box::new(move |pos, _, t, out| {
        for (i, (r, f)) in pos.iter().zip(out.iter_mut()).enumerate() {
            f[2] = nu * (-LAMBDA * (r[2] - z0[i]) + AMP * (OMEGA * t).cos());
        }
        Ok(())
    }));
    m.set_method(method).unwrap();
    m
}

fn exact_offset(t: f64) -> f64 {
    let d = LAMBDA * LAMBDA + OMEGA * OMEGA;
    let p = |t: f64| AMP * (LAMBDA * (OMEGA * t).cos() + OMEGA * (OMEGA * t).sin()) / d;
    p(t) + (Z0 - p(0.0)) * (-LAMBDA * t).exp()
}

/// Max over nodes of |offset - exact| after `duration` h, and the force evaluations used.
fn smooth_error(dt: f64, method: Method, duration: f64) -> (f64, u64) {
    let mut m = smooth_motion(dt, method);
    let z0: Vec<f64> = lattice([6, 4, 2, 1], [0.0; 3], with_dt(dt), 1)
        .tissue()
        .positions()
        .iter()
        .map(|r| r[2])
        .collect();
    m.step((duration / dt).round() as u64).unwrap();
    let t = m.tissue().time();
    let want = exact_offset(t);
    let err = m
        .tissue()
        .positions()
        .iter()
        .zip(&z0)
        .map(|(r, z)| (r[2] - z - want).abs())
        .fold(0.0, f64::max);
    (err, m.force_evaluations())
}

#[test]
fn fixed_step_methods_reach_their_orders_on_a_smooth_motion() {
    for (name, order) in [("euler", 1.0), ("heun", 2.0), ("rk4", 4.0)] {
        let method = Method::parse(name, 0.0).unwrap();
        let errs: Vec<f64> = [0.004, 0.002, 0.001]
            .iter()
            .map(|&dt| smooth_error(dt, method, 0.1).0)
            .collect();
        for w in errs.windows(2) {
            let observed = (w[0] / w[1]).log2();
            println!("{name}: errors {errs:?}, observed order {observed:.3}");
            assert!(
                (observed - order).abs() < 0.15 * order,
                "{name}: observed order {observed} (errors {errs:?}), expected {order}"
            );
        }
    }
}

#[test]
fn bs32_meets_its_tolerance_and_spends_less_when_it_is_looser() {
    let mut last = None;
    for tol in [1e-5, 1e-7, 1e-9] {
        let (err, evals) = smooth_error(0.02, Method::Bs32 { tolerance: tol }, 0.1);
        println!("bs32 tol {tol:e}: error {err:.3e}, {evals} force evaluations");
        // Local control per sub-step; the motion is contracting, so the global error stays near tol.
        assert!(err <= 10.0 * tol, "tol {tol}: error {err}");
        if let Some((e0, n0)) = last {
            assert!(
                err < e0 && evals > n0,
                "tol {tol}: {err} {evals} after {e0} {n0}"
            );
        }
        last = Some((err, evals));
    }
}

#[test]
fn capped_euler_keeps_its_cap_and_is_first_order_in_it() {
    let mut errs = Vec::new();
    for cap in [4e-4, 2e-4, 1e-4] {
        let mut m = smooth_motion(0.02, Method::CappedEuler { tolerance: cap });
        // A sub-step moving any node farther than the cap would now be refused.
        m.set_max_displacement(Some(cap * (1.0 + 1e-9))).unwrap();
        m.step(5).unwrap();
        let (err, _) = smooth_error(0.02, Method::CappedEuler { tolerance: cap }, 0.1);
        errs.push(err);
    }
    for w in errs.windows(2) {
        let observed = (w[0] / w[1]).log2();
        println!("capped_euler errors {errs:?}, order in the cap {observed:.3}");
        assert!((observed - 1.0).abs() < 0.15, "errors {errs:?}");
    }
}

#[test]
fn capped_euler_with_a_wide_cap_is_forward_euler() {
    let run = |method: Method| {
        let mut m = lattice([8, 10, 2, 1], [0.25; 3], with_dt(0.001), 3);
        m.set_method(method).unwrap();
        m.step(200).unwrap();
        (m.tissue().positions().to_vec(), m.force_evaluations())
    };
    let (euler, n_euler) = run(Method::Euler);
    let (capped, n_capped) = run(Method::CappedEuler { tolerance: 1e3 });
    // One sub-step per step; `r + (dt/nu) F` against `r + dt (F/nu)`: rounding only.
    assert_eq!(n_euler, 200);
    assert_eq!(n_capped, 200);
    let d = max_diff(&euler, &capped);
    assert!(
        d < 1e-12,
        "capped Euler with a wide cap differs from Euler by {d}"
    );
}

#[test]
fn switching_back_to_euler_is_the_default_bit_for_bit() {
    let run = |switch: bool| {
        let mut m = lattice([8, 10, 2, 1], [0.25; 3], with_dt(0.001), 2);
        if switch {
            m.set_method(Method::Rk4).unwrap();
            m.set_method(Method::parse("euler", 0.0).unwrap()).unwrap();
        }
        m.step(100).unwrap();
        m.tissue().positions().to_vec()
    };
    assert_eq!(run(false), run(true));
}

#[test]
fn methods_are_deterministic_and_differ_from_euler() {
    let run = |method: Method| {
        let mut m = lattice([8, 10, 2, 1], [0.25; 3], with_dt(0.002), 5);
        m.set_method(method).unwrap();
        m.step(20).unwrap();
        m.tissue().positions().to_vec()
    };
    let euler = run(Method::Euler);
    for method in [
        Method::Heun,
        Method::Rk4,
        Method::Bs32 { tolerance: 1e-3 },
        Method::CappedEuler { tolerance: 3e-3 },
    ] {
        let a = run(method);
        assert_eq!(a, run(method), "{method:?} is not reproducible");
        let d = max_diff(&a, &euler);
        assert!(d > 0.0 && d < 0.05, "{method:?} vs Euler: {d}");
    }
}

#[test]
fn bad_methods_are_refused_and_change_nothing() {
    let mut m = lattice([4, 4, 2, 1], [0.0; 3], Params::default(), 1);
    m.set_method(Method::Heun).unwrap();
    for (name, tol, what) in [
        ("rk5", 0.0, "unknown method \"rk5\""),
        ("bs32", 0.0, "must be finite and > 0"),
        ("bs32", -1e-3, "must be finite and > 0"),
        ("bs32", f64::NAN, "must be finite and > 0"),
        ("capped_euler", f64::INFINITY, "must be finite and > 0"),
        ("rk4", 1e-4, "must be 0"),
        ("euler", f64::NAN, "must be 0"),
    ] {
        let e = Method::parse(name, tol).unwrap_err().to_string();
        assert!(e.contains(what) && e.contains(name), "{name} {tol}: {e}");
    }
    let e = m
        .set_method(Method::Bs32 { tolerance: -1.0 })
        .unwrap_err()
        .to_string();
    assert!(e.contains("tolerance"), "{e}");
    assert_eq!(m.method(), Method::Heun);
    assert!(m.set_max_displacement(Some(0.0)).is_err());
    assert!(m.set_max_displacement(Some(f64::NAN)).is_err());
    assert_eq!(m.max_displacement(), m.tissue().params().cutoff);
}

/// What must not change when a step is refused.
fn state(m: &Model) -> (Vec<Vec3>, f64, u64, String, usize) {
    (
        m.tissue().positions().to_vec(),
        m.tissue().time(),
        m.tissue().steps(),
        format!("{:?} {:?}", m.events(), m.edges()),
        m.surface().len(),
    )
}

#[test]
fn a_dt_too_large_is_refused_and_undone_for_every_method() {
    for method in [
        Method::Euler,
        Method::Heun,
        Method::Rk4,
        Method::Bs32 { tolerance: 1e3 },
        Method::CappedEuler { tolerance: 1e3 },
    ] {
        let mut m = lattice([8, 10, 2, 1], [0.25; 3], with_dt(2.0), 1);
        m.set_method(method).unwrap();
        let before = state(&m);
        let e = m.step(3).unwrap_err();
        assert!(matches!(e, Error::Numerical(_)), "{method:?}: {e}");
        let msg = e.to_string();
        assert!(
            msg.contains("step 1 of 3") && msg.contains("more than the bound 1.5 CD"),
            "{method:?}: {msg}"
        );
        assert!(
            state(&m) == before,
            "{method:?}: the refused step left a trace"
        );
        assert!(m
            .tissue()
            .positions()
            .iter()
            .all(|r| r.iter().all(|x| x.is_finite())));
    }
    // The same bound at the paper's dt never triggers on the relaxation (it moves ~1e-3 CD per step),
    // while a bound below one step's motion does. Forward Euler keeps the connectivity it refreshed at the
    // unchanged positions (MODEL.md pipeline, unchanged): positions, time and ages are restored, and
    // stepping on gives bit for bit what an uninterrupted twin gives. The other methods restore everything.
    for method in [Method::Euler, Method::Rk4, Method::Bs32 { tolerance: 1e-4 }] {
        let make = || {
            let mut m = lattice([8, 10, 2, 1], [0.25; 3], with_dt(0.001), 1);
            m.set_method(method).unwrap();
            m.step(10).unwrap();
            m
        };
        let (mut m, mut twin) = (make(), make());
        m.set_max_displacement(Some(1e-7)).unwrap();
        let before = state(&m);
        let e = m.step(1).unwrap_err();
        assert!(matches!(e, Error::Numerical(_)), "{method:?}: {e}");
        let after = state(&m);
        assert_eq!(
            (&after.0, after.1, after.2),
            (&before.0, before.1, before.2),
            "{method:?}"
        );
        assert_eq!(m.tissue().ages(), twin.tissue().ages());
        if method != Method::Euler {
            assert!(after == before, "{method:?}: the refused step left a trace");
        }
        m.set_max_displacement(None).unwrap();
        m.step(20).unwrap();
        twin.step(20).unwrap();
        assert_eq!(
            m.tissue().positions(),
            twin.tissue().positions(),
            "{method:?}"
        );
    }
}

#[test]
fn a_stage_or_sub_step_that_fails_undoes_the_whole_step() {
    for (method, fail_at) in [
        (Method::Heun, 2),
        (Method::Rk4, 3),
        (Method::Bs32 { tolerance: 1e-4 }, 40),
        (Method::CappedEuler { tolerance: 1e-4 }, 25),
    ] {
        let mut m = lattice([8, 10, 2, 1], [0.25; 3], with_dt(0.01), 4);
        m.set_method(method).unwrap();
        m.step(1).unwrap();
        let used = m.force_evaluations();
        // Adaptive methods: the failure must come after several accepted sub-steps of the event step.
        assert!(used > 1, "{method:?}");
        let before = state(&m);
        let mut calls = 0u64;
        m.add_force(Box::new(move |_, _, _, out| {
            calls += 1;
            if calls == fail_at {
                out[7][1] = f64::NAN;
            }
            Ok(())
        }));
        let e = m.step(1).unwrap_err();
        assert!(matches!(e, Error::Numerical(_)), "{method:?}: {e}");
        assert!(e.to_string().contains("user force 1"), "{e}");
        assert!(
            m.force_evaluations() - used >= fail_at,
            "{method:?}: failed before call {fail_at}"
        );
        assert!(
            state(&m) == before,
            "{method:?}: the failed step left a trace"
        );
        // And the tissue steps on from there.
        m.step(1).unwrap();
    }
}

#[test]
fn the_exact_lattice_stays_flat_and_at_rest() {
    for (method, steps) in [
        (Method::Euler, 10_000u64),
        (Method::Rk4, 2_000),
        (Method::Bs32 { tolerance: 1e-6 }, 2_000),
    ] {
        let mut m = lattice([8, 10, 2, 1], [0.0; 3], with_dt(0.001), 1);
        m.set_method(method).unwrap();
        let r0 = m.tissue().positions().to_vec();
        let e0 = m.events();
        m.step(steps).unwrap();
        let drift = max_diff(&r0, m.tissue().positions());
        let s = sample(&mut m).unwrap();
        println!(
            "{method:?}: {steps} steps, drift {drift:.2e}, mean |G| {:.2e}, z range {:.2e}",
            s.mean_abs_g, s.z_range
        );
        assert!(
            drift < 1e-9,
            "{method:?}: drift {drift} after {steps} steps"
        );
        assert!(s.mean_abs_g < 1e-9, "{method:?}: mean |G| {}", s.mean_abs_g);
        assert_eq!(m.events(), e0, "{method:?}: the connectivity changed");
    }
}

/// The chattering of a nearly flat sheet (the exact lattice with z perturbed by U(-1e-3, 1e-3)) under the
/// paper's `|G|^1.01` with forward Euler at `dt`, over `[t0, t1]`: the level (time mean of mean |G|) and
/// the amplitude, the largest deviation of mean |G| at a step from the mean of its two neighbouring steps
/// (a smooth decay gives ~dt^2 |g''|, orders of magnitude below; the sign flips of G_j give the rest).
fn chatter(dt: f64, t0: f64, t1: f64) -> (f64, f64) {
    let mut m = lattice([8, 10, 2, 1], [0.0, 0.0, 1e-3], with_dt(dt), 1);
    m.step((t0 / dt).round() as u64).unwrap();
    let mut g = Vec::new();
    for _ in 0..((t1 - t0) / dt).round() as u64 {
        m.step(1).unwrap();
        g.push(sample(&mut m).unwrap().mean_abs_g);
    }
    let amp = g
        .windows(3)
        .map(|w| (w[1] - 0.5 * (w[0] + w[2])).abs())
        .fold(0.0, f64::max);
    (g.iter().sum::<f64>() / g.len() as f64, amp)
}

#[test]
fn chattering_of_a_nearly_flat_sheet_is_bounded_and_falls_with_dt() {
    let g0 = {
        let mut m = lattice([8, 10, 2, 1], [0.0, 0.0, 1e-3], with_dt(0.001), 1);
        sample(&mut m).unwrap().mean_abs_g
    };
    let mut last: Option<f64> = None;
    for dt in [0.004, 0.002, 0.001, 0.0005] {
        let (level, amp) = chatter(dt, 0.08, 0.12);
        println!(
            "dt {dt}: mean |G| over [0.08, 0.12] h {level:.3e} (initial {g0:.3e}), chatter amplitude \
             {amp:.3e} ({:.1}% of the level)",
            100.0 * amp / level
        );
        assert!(
            level < 0.1 * g0,
            "dt {dt}: the sheet did not relax: {level} vs {g0}"
        );
        assert!(
            amp < 0.2 * level,
            "dt {dt}: chatter {amp} against the level {level}"
        );
        if let Some(a0) = last {
            assert!(
                amp < a0,
                "dt {dt}: chatter {amp} not below {a0} at twice the step"
            );
        }
        last = Some(amp);
    }
}

#[test]
fn stages_see_user_forces_at_their_own_time() {
    // A force nu * cos(OMEGA t) on every node of the exact lattice: every node moves by sin(OMEGA t)/OMEGA.
    // RK4 integrates it to ~(OMEGA dt)^4; a stage called at the step's start time would be first order.
    let mut m = lattice([4, 4, 2, 1], [0.0; 3], with_dt(0.005), 1);
    let r0 = m.tissue().positions().to_vec();
    let nu = m.tissue().params().nu;
    m.add_force(Box::new(move |_, _, t, out| {
        for f in out.iter_mut() {
            f[0] = nu * (OMEGA * t).cos();
        }
        Ok(())
    }));
    m.set_method(Method::Rk4).unwrap();
    m.step(20).unwrap();
    let t = m.tissue().time();
    let want = (OMEGA * t).sin() / OMEGA;
    let bx = m.tissue().periodic_box();
    let err = m
        .tissue()
        .positions()
        .iter()
        .zip(&r0)
        .map(|(r, q)| {
            let d = r[0] - q[0];
            (d - bx.lx * (d / bx.lx).round() - want).abs()
        })
        .fold(0.0, f64::max);
    assert!(
        err < 1e-6,
        "RK4 with stage times: error {err} (want {want})"
    );
}

#[test]
fn smoothed_bending_potential_is_named_and_off_by_default() {
    let delta_params = |delta: f64| Params {
        bending_delta: delta,
        ..Params::default()
    };
    assert_eq!(Params::default().bending_delta, 0.0);
    assert!(Params::default().set("bending_delta", -1e-3).is_err());
    // Flat lattice: G_j = 0 everywhere, so every surface vertex holds beta delta^alpha, and no force.
    let delta = 0.05;
    let mut m = lattice([8, 10, 2, 1], [0.0; 3], delta_params(delta), 1);
    let e = m.energies().unwrap();
    let p = *m.tissue().params();
    let want = 80.0 * p.beta * delta.powf(p.alpha);
    assert!(
        (e.bending - want).abs() < 1e-9 * want,
        "flat energy {} against {want}",
        e.bending
    );
    let mut f = vec![[0.0; 3]; m.len()];
    m.forces(&mut f).unwrap();
    assert!(f.iter().flatten().all(|v| v.abs() < 1e-9));
    // On a perturbed tissue: -grad U by central differences, at a node of the epithelium.
    let mut m = lattice([8, 10, 2, 1], [0.1; 3], delta_params(delta), 2);
    let mut f = vec![[0.0; 3]; m.len()];
    m.forces(&mut f).unwrap();
    let i = m
        .tissue()
        .kinds()
        .iter()
        .position(|k| *k == epithelium::Kind::Epithelial)
        .unwrap();
    let r0 = m.tissue().positions().to_vec();
    let h = 1e-6;
    for d in 0..3 {
        let mut u = [0.0; 2];
        for (s, sign) in [1.0, -1.0].iter().enumerate() {
            let mut r = r0.clone();
            r[i][d] += sign * h;
            m.set_positions(&r).unwrap();
            let e = m.energies().unwrap();
            u[s] = e.spring + e.bending;
        }
        let fd = -(u[0] - u[1]) / (2.0 * h);
        assert!(
            (fd - f[i][d]).abs() < 1e-5 * (1.0 + fd.abs()),
            "axis {d}: force {} against -dU/dx {fd}",
            f[i][d]
        );
    }
    m.set_positions(&r0).unwrap();
    // It changes the motion, and smoothly: stepping stays finite.
    let run = |delta: f64| {
        let mut m = lattice([8, 10, 2, 1], [0.25; 3], delta_params(delta), 1);
        m.step(100).unwrap();
        m.tissue().positions().to_vec()
    };
    let (a, b) = (run(0.0), run(delta));
    assert!(max_diff(&a, &b) > 1e-6);
}

#[test]
fn checkpoints_resume_every_method_bit_for_bit() {
    for method in [
        Method::Heun,
        Method::Rk4,
        Method::Bs32 { tolerance: 1e-3 },
        Method::CappedEuler { tolerance: 1e-2 },
    ] {
        let make = || {
            let mut m = lattice([8, 10, 2, 1], [0.25; 3], with_dt(0.002), 6);
            m.set_method(method).unwrap();
            m.set_max_displacement(Some(0.75)).unwrap();
            m.step(10).unwrap();
            m
        };
        let mut whole = make();
        whole.step(10).unwrap();
        // The checkpoint (format version 2) stores the method and the displacement bound.
        let (mut resumed, _) = Model::restore(&make().checkpoint(Vec::new())).unwrap();
        assert_eq!(resumed.method(), method);
        assert_eq!(resumed.max_displacement(), 0.75);
        resumed.step(10).unwrap();
        assert_eq!(
            resumed.tissue().positions(),
            whole.tissue().positions(),
            "{method:?}"
        );
    }
}

#[test]
fn events_stay_on_the_dt_grid_whatever_the_method() {
    use epithelium::lifecycle::{Proliferation, Turnover};
    use epithelium::model::StepOptions;
    // Divisions and renewal onsets depend on the cycle clocks, ages and the random stream only (anoikis
    // and density death off), so every method must make the same events in the same steps.
    let run = |method: Method| {
        let mut m = lattice([6, 6, 2, 1], [0.1; 3], with_dt(0.002), 9);
        m.set_options(StepOptions {
            turnover: Turnover {
                proliferation: Proliferation::All,
                renewal: true,
                ..Turnover::default()
            },
            ..StepOptions::default()
        })
        .unwrap();
        m.set_method(method).unwrap();
        let mut log = Vec::new();
        for _ in 0..30 {
            m.step(20).unwrap();
            let e = m.events();
            log.push((m.tissue().steps(), e.divisions, e.apoptosis_onsets, m.len()));
        }
        log
    };
    let euler = run(Method::Euler);
    let last = euler.last().unwrap();
    assert!(last.1 > 0 && last.2 > 0, "no events to compare: {last:?}");
    for method in [
        Method::Heun,
        Method::Rk4,
        Method::CappedEuler { tolerance: 3e-3 },
    ] {
        assert_eq!(run(method), euler, "{method:?}");
    }
}

#[test]
fn pins_and_the_z_anchor_hold_for_every_method() {
    use epithelium::model::StepOptions;
    for method in [
        Method::Heun,
        Method::Rk4,
        Method::Bs32 { tolerance: 1e-3 },
        Method::CappedEuler { tolerance: 3e-3 },
    ] {
        // Pinned: epithelial z exactly at the pin height after every step.
        let mut m = lattice([8, 10, 2, 1], [0.2; 3], with_dt(0.002), 3);
        let z = m.mean_epithelial_height().unwrap();
        m.set_options(StepOptions {
            pin_height: Some(z),
            ..StepOptions::default()
        })
        .unwrap();
        m.set_method(method).unwrap();
        m.step(10).unwrap();
        let t = m.tissue();
        assert!(t
            .positions()
            .iter()
            .zip(t.kinds())
            .filter(|(_, k)| **k == epithelium::Kind::Epithelial)
            .all(|(r, _)| r[2] == z));
        // z anchor: the mean z of the cells does not move (every stage removes the cells' mean z force),
        // though a user force pushes every node up.
        let mut m = lattice([8, 10, 2, 1], [0.2; 3], with_dt(0.002), 3);
        m.set_options(StepOptions {
            z_anchor: true,
            ..StepOptions::default()
        })
        .unwrap();
        m.set_method(method).unwrap();
        // A net upward push (the model forces of the cells sum to zero by themselves).
        m.add_force(Box::new(|pos, _, _, out| {
            for (f, r) in out.iter_mut().zip(pos) {
                f[2] = 1.0 + 0.5 * r[0].sin();
            }
            Ok(())
        }));
        let mean_z = |m: &Model| {
            let t = m.tissue();
            let (s, c) = t
                .positions()
                .iter()
                .zip(t.kinds())
                .filter(|(_, k)| k.is_cell())
                .fold((0.0, 0.0), |(s, c), (r, _)| (s + r[2], c + 1.0));
            s / c
        };
        let z0 = mean_z(&m);
        m.step(10).unwrap();
        let drift = (mean_z(&m) - z0).abs();
        assert!(drift < 1e-12, "{method:?}: mean cell z moved {drift}");
    }
}

#[test]
fn a_scene_selects_the_method_and_resumes_with_it() {
    use epithelium::scene::file::Scene;
    use epithelium::scene::run::{build_model, run_realisation, Sample};
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/relaxation.toml"
    ))
    .unwrap();
    let with = |method: &str| {
        let t = text.replace(
            "sample_every = 0.01",
            &format!("sample_every = 0.01\n{method}"),
        );
        Scene::parse(&t, "relaxation.toml").unwrap()
    };
    let (euler, heun) = (with(""), with("method = \"heun\""));
    assert_eq!(heun.method, Method::Heun);
    let end = |s: &Scene, ck: Option<(&std::path::Path, u64, bool)>, duration: f64| {
        let v = &s.variants[0];
        run_realisation(s, v, 0, s.seed, duration, None, ck, |_| {})
            .unwrap()
            .samples
    };
    let a = end(&heun, None, 0.04);
    let b = end(&euler, None, 0.04);
    assert_ne!(a.last().unwrap().mean_abs_g, b.last().unwrap().mean_abs_g);
    // The scene's run is the model's with that method, bit for bit.
    let mut m = build_model(&heun, &heun.variants[0], heun.seed).unwrap();
    assert_eq!(m.method(), Method::Heun);
    m.step(40).unwrap();
    assert_eq!(sample(&mut m).unwrap(), *a.last().unwrap());
    // Checkpoint at 0.02 h, resume to 0.04 h: the method comes from the scene again, and the run goes on
    // bit for bit. (Not the `repairs` counter: the restored connectivity is built afresh, so the first
    // refresh after a resume has nothing to repair. Forward Euler does the same on this scene.)
    let dir = std::env::temp_dir().join(format!("epithelium-steppers-ck-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let ck = dir.join("r0.ckpt");
    end(&heun, Some((&ck, 10, false)), 0.03);
    assert!(ck.exists());
    let resumed = end(&heun, Some((&ck, 0, true)), 0.04);
    let physics = |s: &[Sample]| -> Vec<Sample> {
        s.iter()
            .map(|x| {
                let mut x = *x;
                x.events.repairs = 0;
                x
            })
            .collect()
    };
    assert_eq!(physics(&resumed), physics(&a));
    let _ = std::fs::remove_dir_all(&dir);
}
