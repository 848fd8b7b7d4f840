//! Threads through the C ABI (issue 9): eight tissues stepped on eight threads at once give bit for bit the
//! results of stepping them one after another, and `epi_last_error` is per thread.
//!
//! The tests call the exported `extern "C"` functions exactly as a C host does (raw pointers, status codes,
//! `epi_last_error`), with turnover, a user force callback and its user pointer on every thread.

use std::ffi::{c_void, CStr, CString};
use std::ptr::{null, null_mut};
use std::sync::{Arc, Barrier};

use epithelium::ffi::*;
use epithelium::integrate::EventCounts;

fn last() -> String {
    unsafe { CStr::from_ptr(epi_last_error()) }
        .to_string_lossy()
        .into_owned()
}

/// A user force through the C callback type: a pull towards `z = *user` on epithelial nodes, so that the
/// user pointer and the callback are exercised on every thread.
unsafe extern "C" fn pull(
    user: *mut c_void,
    n: usize,
    xyz: *const f64,
    kinds: *const i32,
    _t: f64,
    f: *mut f64,
) -> i32 {
    let z0 = *(user as *const f64);
    let xyz = std::slice::from_raw_parts(xyz, 3 * n);
    let kinds = std::slice::from_raw_parts(kinds, n);
    let f = std::slice::from_raw_parts_mut(f, 3 * n);
    for i in 0..n {
        if kinds[i] == EPI_EPITHELIAL {
            f[3 * i + 2] = 0.5 * (z0 - xyz[3 * i + 2]);
        }
    }
    0
}

/// Everything observable of a tissue after the run, as bits.
#[derive(Debug, PartialEq, Eq)]
struct Outcome {
    status: i32,
    time: u64,
    pos: Vec<u64>,
    ids: Vec<u64>,
    kinds: Vec<i32>,
    states: Vec<i32>,
    ages: Vec<u64>,
    forces: Vec<u64>,
    events: [u64; 6],
}

const STEPS: u64 = 30;

/// Creates tissue `k` (its own seed and perturbation), steps it with turnover and a user force, and reads
/// everything back.
fn run_one(k: u64) -> Outcome {
    unsafe {
        let mut t: *mut epi_tissue = null_mut();
        let perturb = [0.1, 0.1, 0.05];
        let mut p = std::mem::zeroed();
        epi_params_default(&mut p);
        // Short cycles so that divisions, onsets and removals happen within the run. No bending: this
        // tiny, fast-cycling tissue opens holes in S^E (README, Known problems) where the bending force
        // throws nodes further in one step than the step's displacement bound allows.
        for (name, v) in [
            ("beta", 0.0),
            ("cycle_min", 0.02),
            ("cycle_max", 0.05),
            ("min_death_age", 0.01),
            ("apoptosis_duration", 0.02),
        ] {
            let c = CString::new(name).unwrap();
            assert_eq!(epi_params_set(&mut p, c.as_ptr(), v), EPI_OK, "{}", last());
        }
        let s = epi_tissue_new_lattice(4, 4, 2, 1, perturb.as_ptr(), &p, 100 + k, &mut t);
        assert_eq!(s, EPI_OK, "{}", last());
        for (name, v) in [("proliferation", 1.0), ("renewal", 1.0), ("anoikis", 1.0)] {
            let c = CString::new(name).unwrap();
            assert_eq!(
                epi_tissue_set_option(t, c.as_ptr(), v),
                EPI_OK,
                "{}",
                last()
            );
        }
        let mut z0: f64 = 0.7 + 0.01 * k as f64;
        let mut id = 0u32;
        let s = epi_tissue_add_force(t, Some(pull), &mut z0 as *mut f64 as *mut c_void, &mut id);
        assert_eq!(s, EPI_OK, "{}", last());
        let status = epi_tissue_step(t, STEPS);
        let n = epi_tissue_len(t);
        let mut time = 0.0;
        assert_eq!(epi_tissue_time(t, &mut time), EPI_OK);
        let mut pos = vec![0.0; 3 * n];
        let mut ids = vec![0u64; n];
        let mut kinds = vec![0i32; n];
        let mut states = vec![0i32; n];
        let mut ages = vec![0.0; n];
        let mut forces = vec![0.0; 3 * n];
        assert_eq!(epi_tissue_positions(t, pos.as_mut_ptr(), pos.len()), EPI_OK);
        assert_eq!(epi_tissue_ids(t, ids.as_mut_ptr(), n), EPI_OK);
        assert_eq!(epi_tissue_kinds(t, kinds.as_mut_ptr(), n), EPI_OK);
        assert_eq!(epi_tissue_states(t, states.as_mut_ptr(), n), EPI_OK);
        assert_eq!(epi_tissue_ages(t, ages.as_mut_ptr(), n), EPI_OK);
        assert_eq!(
            epi_tissue_forces(t, forces.as_mut_ptr(), forces.len()),
            EPI_OK,
            "{}",
            last()
        );
        let mut e = EventCounts::default();
        assert_eq!(epi_tissue_events(t, &mut e), EPI_OK);
        epi_tissue_free(t);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        Outcome {
            status,
            time: time.to_bits(),
            pos: bits(&pos),
            ids,
            kinds,
            states,
            ages: bits(&ages),
            forces: bits(&forces),
            events: [
                e.divisions,
                e.apoptosis_onsets,
                e.apoptotic_removals,
                e.anoikis_removals,
                e.rebuilds,
                e.repairs,
            ],
        }
    }
}

#[test]
fn eight_tissues_on_eight_threads_equal_one_after_another() {
    let sequential: Vec<Outcome> = (0..8).map(run_one).collect();
    for (k, o) in sequential.iter().enumerate() {
        assert_eq!(o.status, EPI_OK, "tissue {k} failed to step");
    }
    // The run must exercise what could race: events happened and tissues differ from one another.
    let total = |e: usize| sequential.iter().map(|o| o.events[e]).sum::<u64>();
    // (Divisions and removals are followed incrementally by the connectivity, not rebuilt.)
    assert!(
        total(0) > 0 && total(1) > 0 && total(2) > 0 && total(5) > 0,
        "divisions, onsets, removals and repairs must happen for the test to exercise turnover"
    );
    assert_ne!(sequential[0].pos, sequential[1].pos);
    // All eight start together (a barrier), and run at the same time.
    let barrier = Arc::new(Barrier::new(8));
    let handles: Vec<_> = (0..8)
        .map(|k| {
            let b = Arc::clone(&barrier);
            std::thread::spawn(move || {
                b.wait();
                run_one(k)
            })
        })
        .collect();
    let parallel: Vec<Outcome> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    for (k, (s, p)) in sequential.iter().zip(&parallel).enumerate() {
        assert_eq!(
            s, p,
            "tissue {k}: threaded run differs from the sequential one"
        );
    }
}

#[test]
fn last_error_is_per_thread_under_concurrent_failures() {
    let n = 8;
    let barrier = Arc::new(Barrier::new(n));
    let handles: Vec<_> = (0..n)
        .map(|i| {
            let b = Arc::clone(&barrier);
            std::thread::spawn(move || unsafe {
                assert_eq!(
                    last(),
                    "",
                    "thread {i}: a new thread starts with no message"
                );
                let mut p = std::mem::zeroed();
                epi_params_default(&mut p);
                let name = CString::new(format!("no_such_parameter_{i}")).unwrap();
                let s = epi_params_set(&mut p, name.as_ptr(), 1.0);
                assert_eq!(s, EPI_ERR_INVALID_ARGUMENT);
                let mine = last();
                assert!(mine.starts_with("epi_params_set: "), "{mine}");
                assert!(mine.contains(&format!("no_such_parameter_{i}")), "{mine}");
                // Every thread has failed; now thread 0 fails again, differently, while the others wait.
                b.wait();
                if i == 0 {
                    assert_eq!(epi_tissue_positions(null(), null_mut(), 0), EPI_ERR_NULL);
                    assert!(last().contains("epi_tissue_positions"), "{}", last());
                }
                b.wait();
                // A successful call leaves the message alone, and the others' failures never touch it.
                assert_eq!(epi_params_get(&p, c"k".as_ptr(), &mut 0.0), EPI_OK);
                let now = last();
                if i == 0 {
                    assert!(
                        now.starts_with("epi_tissue_positions: argument `t` is NULL"),
                        "{now}"
                    );
                } else {
                    assert_eq!(now, mine, "thread {i}: another thread's failure changed it");
                }
                now
            })
        })
        .collect();
    let msgs: Vec<String> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    for (i, m) in msgs.iter().enumerate().skip(1) {
        assert!(m.contains(&format!("no_such_parameter_{i}")), "{m}");
        for (j, other) in msgs.iter().enumerate() {
            if j != i {
                assert_ne!(m, other);
            }
        }
    }
}
