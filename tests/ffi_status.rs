//! Every status code of the C ABI (issue 9), each produced by a real call through the exported functions,
//! with its message checked (the function, what was wrong, the value) and, where a tissue is involved,
//! that the failed call changed nothing and the tissue still works afterwards.

use std::ffi::{c_void, CStr, CString};
use std::ptr::{null, null_mut};

use epithelium::ffi::*;

fn last() -> String {
    unsafe { CStr::from_ptr(epi_last_error()) }
        .to_string_lossy()
        .into_owned()
}

fn name(s: epi_status) -> String {
    unsafe { CStr::from_ptr(epi_status_name(s)) }
        .to_string_lossy()
        .into_owned()
}

/// Asserts the status, its name, and that the message starts with `prefix` and contains every `parts`.
#[track_caller]
fn expect(s: epi_status, want: epi_status, want_name: &str, prefix: &str, parts: &[&str]) {
    let m = last();
    assert_eq!(s, want, "got {} ({m}), wanted {want_name}", name(s));
    assert_eq!(name(s), want_name);
    assert!(
        m.starts_with(prefix),
        "message {m:?} does not start with {prefix:?}"
    );
    for p in parts {
        assert!(m.contains(p), "message {m:?} lacks {p:?}");
    }
}

/// A small perturbed lattice.
fn tissue(seed: u64) -> *mut epi_tissue {
    let mut t = null_mut();
    let perturb = [0.1, 0.1, 0.1];
    let s = unsafe { epi_tissue_new_lattice(4, 4, 2, 1, perturb.as_ptr(), null(), seed, &mut t) };
    assert_eq!(s, EPI_OK, "{}", last());
    t
}

/// Time and positions as bits: what "changed nothing" compares.
fn snapshot(t: *const epi_tissue) -> (u64, Vec<u64>) {
    unsafe {
        let n = epi_tissue_len(t);
        let mut xyz = vec![0.0; 3 * n];
        assert_eq!(epi_tissue_positions(t, xyz.as_mut_ptr(), xyz.len()), EPI_OK);
        let mut time = 0.0;
        assert_eq!(epi_tissue_time(t, &mut time), EPI_OK);
        (time.to_bits(), xyz.iter().map(|v| v.to_bits()).collect())
    }
}

#[test]
fn ok_leaves_the_last_error_alone() {
    unsafe {
        let mut p = std::mem::zeroed();
        epi_params_default(&mut p);
        let s = epi_params_set(&mut p, c"no_such".as_ptr(), 1.0);
        assert_eq!(s, EPI_ERR_INVALID_ARGUMENT);
        let before = last();
        let t = tissue(1);
        assert_eq!(name(EPI_OK), "EPI_OK");
        assert_eq!(epi_tissue_step(t, 2), EPI_OK);
        assert_eq!(
            last(),
            before,
            "a successful call does not touch the message"
        );
        assert_eq!(snapshot(t).0, 0.002f64.to_bits());
        epi_tissue_free(t);
    }
}

#[test]
fn null_names_the_argument() {
    unsafe {
        let mut v = 0.0;
        expect(
            epi_tissue_time(null(), &mut v),
            EPI_ERR_NULL,
            "EPI_ERR_NULL",
            "epi_tissue_time: argument `t` is NULL",
            &[],
        );
        let mut p = std::mem::zeroed();
        epi_params_default(&mut p);
        let before = p;
        expect(
            epi_params_set(&mut p, null(), 1.0),
            EPI_ERR_NULL,
            "EPI_ERR_NULL",
            "epi_params_set: argument `name` is NULL",
            &[],
        );
        assert_eq!(p, before);
        let t = tissue(2);
        let s0 = snapshot(t);
        expect(
            epi_tissue_set_positions(t, null(), 3 * epi_tissue_len(t)),
            EPI_ERR_NULL,
            "EPI_ERR_NULL",
            "epi_tissue_set_positions: argument `xyz` is NULL",
            &[],
        );
        assert_eq!(snapshot(t), s0);
        expect(
            epi_tissue_add_force(t, None, null_mut(), &mut 0),
            EPI_ERR_NULL,
            "EPI_ERR_NULL",
            "epi_tissue_add_force: argument `f` is NULL",
            &[],
        );
        epi_tissue_free(t);
    }
}

#[test]
fn invalid_argument_names_argument_and_value() {
    unsafe {
        let xyz = [0.5, 0.5, 0.0, 1.5, 0.5, 0.0];
        let kinds = [1, 7];
        let mut out = null_mut();
        expect(
            epi_tissue_new(
                2,
                xyz.as_ptr(),
                kinds.as_ptr(),
                4.0,
                4.0,
                null(),
                1,
                &mut out,
            ),
            EPI_ERR_INVALID_ARGUMENT,
            "EPI_ERR_INVALID_ARGUMENT",
            "epi_tissue_new: invalid argument: ",
            &["`kinds[1]` = 7"],
        );
        assert!(out.is_null(), "a failed creation writes no handle");
        let mut p = std::mem::zeroed();
        epi_params_default(&mut p);
        let before = p;
        expect(
            epi_params_set(&mut p, c"beta".as_ptr(), f64::NAN),
            EPI_ERR_INVALID_ARGUMENT,
            "EPI_ERR_INVALID_ARGUMENT",
            "epi_params_set: invalid argument: ",
            &["beta", "NaN"],
        );
        assert_eq!(p, before);
        let t = tissue(3);
        let s0 = snapshot(t);
        let n = epi_tissue_len(t);
        let xyz = vec![0.25; 3 * n];
        expect(
            epi_tissue_set_positions(t, xyz.as_ptr(), 3 * n - 1),
            EPI_ERR_INVALID_ARGUMENT,
            "EPI_ERR_INVALID_ARGUMENT",
            "epi_tissue_set_positions: invalid argument: ",
            &[
                &format!("`len` = {}", 3 * n - 1),
                &format!("{} doubles", 3 * n),
            ],
        );
        expect(
            epi_tissue_remove_force(t, 42),
            EPI_ERR_INVALID_ARGUMENT,
            "EPI_ERR_INVALID_ARGUMENT",
            "epi_tissue_remove_force: invalid argument: ",
            &["`id` = 42"],
        );
        assert_eq!(snapshot(t), s0);
        epi_tissue_free(t);
    }
}

#[test]
fn buffer_too_small_says_the_needed_length() {
    unsafe {
        let t = tissue(4);
        let n = epi_tissue_len(t);
        let mut xyz = vec![0.0; 3 * n - 1];
        expect(
            epi_tissue_positions(t, xyz.as_mut_ptr(), xyz.len()),
            EPI_ERR_BUFFER_TOO_SMALL,
            "EPI_ERR_BUFFER_TOO_SMALL",
            "epi_tissue_positions: buffer `xyz` too small: ",
            &[
                &format!("length {}", 3 * n - 1),
                &format!("{} elements needed", 3 * n),
            ],
        );
        assert!(
            xyz.iter().all(|v| *v == 0.0),
            "nothing written into a short buffer"
        );
        let mut needed = 0usize;
        assert_eq!(epi_tissue_edges(t, null_mut(), 0, &mut needed), EPI_OK);
        assert!(needed > 2);
        let mut pairs = vec![0u32; needed - 2];
        let mut needed2 = 0usize;
        expect(
            epi_tissue_edges(t, pairs.as_mut_ptr(), pairs.len(), &mut needed2),
            EPI_ERR_BUFFER_TOO_SMALL,
            "EPI_ERR_BUFFER_TOO_SMALL",
            "epi_tissue_edges: buffer `pairs` too small: ",
            &[&format!("{needed} elements needed")],
        );
        assert_eq!(needed2, needed, "the needed length is written");
        epi_tissue_free(t);
    }
}

/// A user force that is fine for `*user` calls, then gives NaN on node 5 (counting its calls).
unsafe extern "C" fn nan_after(
    user: *mut c_void,
    n: usize,
    _xyz: *const f64,
    _k: *const i32,
    _t: f64,
    f: *mut f64,
) -> i32 {
    let left = &mut *(user as *mut u32);
    if *left == 0 {
        std::slice::from_raw_parts_mut(f, 3 * n)[3 * 5 + 1] = f64::NAN;
    } else {
        *left -= 1;
    }
    0
}

unsafe extern "C" fn fails_with_7(
    _u: *mut c_void,
    _n: usize,
    _x: *const f64,
    _k: *const i32,
    _t: f64,
    _f: *mut f64,
) -> i32 {
    7
}

#[test]
fn numerical_rolls_back_the_failing_step_only() {
    unsafe {
        let t = tissue(5);
        let reference = tissue(5);
        assert_eq!(epi_tissue_step(reference, 2), EPI_OK);
        let mut left = 2u32;
        let mut id = 0;
        let f = Some(nan_after as _);
        assert_eq!(
            epi_tissue_add_force(t, f, &mut left as *mut u32 as *mut c_void, &mut id),
            EPI_OK
        );
        expect(
            epi_tissue_step(t, 5),
            EPI_ERR_NUMERICAL,
            "EPI_ERR_NUMERICAL",
            "epi_tissue_step: numerical failure: step 3 of 5: ",
            &[&format!(
                "user force {id} gave a non-finite force on node 5"
            )],
        );
        assert_eq!(
            snapshot(t),
            snapshot(reference),
            "steps 1 and 2 kept, step 3 undone"
        );
        assert_eq!(epi_tissue_remove_force(t, id), EPI_OK);
        assert_eq!(epi_tissue_step(t, 1), EPI_OK, "{}", last());
        epi_tissue_free(t);
        epi_tissue_free(reference);
    }
}

#[test]
fn geometry_refuses_coincident_nodes_and_keeps_the_connectivity() {
    unsafe {
        // Two nodes at the same point among a lattice's.
        let t = tissue(6);
        let n = epi_tissue_len(t);
        let mut xyz = vec![0.0; 3 * n];
        assert_eq!(epi_tissue_positions(t, xyz.as_mut_ptr(), xyz.len()), EPI_OK);
        let mut kinds = vec![0i32; n];
        assert_eq!(epi_tissue_kinds(t, kinds.as_mut_ptr(), n), EPI_OK);
        let mut bx = (0.0, 0.0);
        assert_eq!(epi_tissue_box(t, &mut bx.0, &mut bx.1), EPI_OK);
        let mut bad = xyz.clone();
        bad.copy_within(3 * 20..3 * 21, 3 * 21);
        let mut out = null_mut();
        expect(
            epi_tissue_new(
                n,
                bad.as_ptr(),
                kinds.as_ptr(),
                bx.0,
                bx.1,
                null(),
                1,
                &mut out,
            ),
            EPI_ERR_GEOMETRY,
            "EPI_ERR_GEOMETRY",
            "epi_tissue_new: geometry error: ",
            &["points 20 and 21 coincide"],
        );
        assert!(out.is_null());
        // The same through set_positions + remesh: refused, the previous connectivity stays.
        let mut edges = 0usize;
        assert_eq!(epi_tissue_edges(t, null_mut(), 0, &mut edges), EPI_OK);
        assert_eq!(epi_tissue_set_positions(t, bad.as_ptr(), bad.len()), EPI_OK);
        expect(
            epi_tissue_remesh(t),
            EPI_ERR_GEOMETRY,
            "EPI_ERR_GEOMETRY",
            "epi_tissue_remesh: geometry error: ",
            &["points 20 and 21 coincide"],
        );
        let mut after = 0usize;
        assert_eq!(epi_tissue_edges(t, null_mut(), 0, &mut after), EPI_OK);
        assert_eq!(after, edges);
        assert_eq!(epi_tissue_set_positions(t, xyz.as_ptr(), xyz.len()), EPI_OK);
        assert_eq!(epi_tissue_remesh(t), EPI_OK, "{}", last());
        epi_tissue_free(t);
    }
}

#[test]
fn callback_failure_undoes_the_step() {
    unsafe {
        let t = tissue(7);
        assert_eq!(epi_tissue_step(t, 3), EPI_OK);
        let s0 = snapshot(t);
        let mut id = 0;
        assert_eq!(
            epi_tissue_add_force(t, Some(fails_with_7), null_mut(), &mut id),
            EPI_OK
        );
        expect(
            epi_tissue_step(t, 4),
            EPI_ERR_CALLBACK,
            "EPI_ERR_CALLBACK",
            "epi_tissue_step: callback failed: step 1 of 4: ",
            &[&format!("user force {id} failed: the callback returned 7")],
        );
        assert_eq!(snapshot(t), s0);
        epi_tissue_free(t);
    }
}

#[test]
fn io_names_the_file_and_what_was_wrong() {
    let dir = std::env::temp_dir().join(format!("epi-status-io-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let c = |p: &std::path::Path| CString::new(p.to_str().unwrap()).unwrap();
    unsafe {
        let t = tissue(8);
        assert_eq!(epi_tissue_step(t, 3), EPI_OK);
        // Saving into a folder that does not exist.
        let nowhere = dir.join("missing").join("t.ckpt");
        expect(
            epi_tissue_save(t, c(&nowhere).as_ptr()),
            EPI_ERR_IO,
            "EPI_ERR_IO",
            "epi_tissue_save: I/O error: ",
            &[nowhere.to_str().unwrap()],
        );
        // Loading a file that does not exist: *out untouched.
        let mut out = null_mut();
        expect(
            epi_tissue_load(c(&nowhere).as_ptr(), &mut out),
            EPI_ERR_IO,
            "EPI_ERR_IO",
            "epi_tissue_load: I/O error: ",
            &[nowhere.to_str().unwrap()],
        );
        assert!(out.is_null());
        // A good file round-trips; the loaded tissue steps on bit for bit.
        let good = dir.join("t.ckpt");
        assert_eq!(epi_tissue_save(t, c(&good).as_ptr()), EPI_OK, "{}", last());
        assert_eq!(
            epi_tissue_load(c(&good).as_ptr(), &mut out),
            EPI_OK,
            "{}",
            last()
        );
        assert_eq!(snapshot(out), snapshot(t));
        assert_eq!(epi_tissue_step(t, 5), EPI_OK);
        assert_eq!(epi_tissue_step(out, 5), EPI_OK);
        assert_eq!(snapshot(out), snapshot(t));
        epi_tissue_free(out);
        // A truncated file and one with a flipped byte are refused with the reason.
        let bytes = std::fs::read(&good).unwrap();
        let cut = dir.join("cut.ckpt");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let mut out = null_mut();
        expect(
            epi_tissue_load(c(&cut).as_ptr(), &mut out),
            EPI_ERR_IO,
            "EPI_ERR_IO",
            "epi_tissue_load: I/O error: ",
            &["cut.ckpt", "checksum mismatch"],
        );
        let mut flipped = bytes.clone();
        flipped[100] ^= 1;
        std::fs::write(&cut, &flipped).unwrap();
        expect(
            epi_tissue_load(c(&cut).as_ptr(), &mut out),
            EPI_ERR_IO,
            "EPI_ERR_IO",
            "epi_tissue_load: I/O error: ",
            &["checksum mismatch"],
        );
        std::fs::write(&cut, b"not a checkpoint at all").unwrap();
        expect(
            epi_tissue_load(c(&cut).as_ptr(), &mut out),
            EPI_ERR_IO,
            "EPI_ERR_IO",
            "epi_tissue_load: I/O error: ",
            &["bad magic"],
        );
        assert!(out.is_null());
        // A state that could not be loaded back (a node moved outside the box) is refused, nothing written.
        let n = epi_tissue_len(t);
        let mut xyz = vec![0.0; 3 * n];
        assert_eq!(epi_tissue_positions(t, xyz.as_mut_ptr(), xyz.len()), EPI_OK);
        xyz[0] = -3.0;
        assert_eq!(epi_tissue_set_positions(t, xyz.as_ptr(), xyz.len()), EPI_OK);
        let refused = dir.join("refused.ckpt");
        expect(
            epi_tissue_save(t, c(&refused).as_ptr()),
            EPI_ERR_INVALID_ARGUMENT,
            "EPI_ERR_INVALID_ARGUMENT",
            "epi_tissue_save: invalid argument: `t` cannot be checkpointed as it is",
            &["outside the periodic box"],
        );
        assert!(!refused.exists());
        epi_tissue_free(t);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn panic_is_caught_at_the_boundary_and_the_host_goes_on() {
    // No input makes the library panic today (the fuzzers look for one); the test-only hook makes the real
    // boundary of a real call panic, as an internal bug would, before the call's body runs.
    unsafe {
        let t = tissue(9);
        let s0 = snapshot(t);
        panic_in_next_call_for_tests();
        expect(
            epi_tissue_step(t, 10),
            EPI_ERR_PANIC,
            "EPI_ERR_PANIC",
            "epi_tissue_step: internal error (panic caught at the C boundary): ",
            &["test-only panic injected"],
        );
        assert_eq!(snapshot(t), s0, "the call did not run");
        // The hook fires once; the thread, the tissue and the library go on working.
        assert_eq!(epi_tissue_step(t, 1), EPI_OK, "{}", last());
        assert_ne!(snapshot(t), s0);
        epi_tissue_free(t);
    }
}
