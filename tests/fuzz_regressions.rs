//! Regression tests of what the fuzzers found (issue 9), through the C ABI. Each input used to make the
//! library panic on an integer overflow (caught at the boundary as EPI_ERR_PANIC in debug builds, wrapping
//! silently in release builds) or try to build an unbounded number of periodic images; each is now refused
//! with a message saying what was wrong, and the tissue is unchanged. The fuzzers' own inputs are in
//! fuzz/corpus/ (crash-*), replayed by tests/fuzz_corpus.rs.

use std::ffi::{c_void, CStr};
use std::ptr::{null, null_mut};

use epithelium::ffi::*;

fn last() -> String {
    unsafe { CStr::from_ptr(epi_last_error()) }
        .to_string_lossy()
        .into_owned()
}

#[test]
fn a_box_far_narrower_than_the_image_margin_is_a_geometry_error() {
    // tissue_new: a tiny box, and nodes spread over a huge z range, needed periodic images without bound
    // (an i32 overflow in the image count of the triangulation).
    let cases: [(&[f64], f64, f64); 3] = [
        (&[0.0001, 0.0001, 0.0, 0.0002, 0.0003, 1.0], 1e-3, 1e-3),
        (&[0.5, 0.5, 0.0, 1.5, 2.5, 1e40], 4.0, 4.0),
        (&[1e-300, 0.0, 0.0, 0.0, 0.0, 1.0], 5e-300, 1.0),
    ];
    for (xyz, bx, by) in cases {
        let kinds = [1, 2];
        let mut t = null_mut();
        let s =
            unsafe { epi_tissue_new(2, xyz.as_ptr(), kinds.as_ptr(), bx, by, null(), 1, &mut t) };
        assert_eq!(s, EPI_ERR_GEOMETRY, "box {bx} x {by}: {}", last());
        assert!(t.is_null());
        let m = last();
        assert!(
            m.starts_with("epi_tissue_new: geometry error: box too small for the nodes"),
            "{m}"
        );
        assert!(m.contains("box lengths deep, at most 4"), "{m}");
    }
}

fn lattice() -> (*mut epi_tissue, Vec<f64>) {
    let mut t = null_mut();
    let perturb = [0.1, 0.1, 0.1];
    assert_eq!(
        unsafe { epi_tissue_new_lattice(4, 4, 2, 1, perturb.as_ptr(), null(), 3, &mut t) },
        EPI_OK
    );
    let n = unsafe { epi_tissue_len(t) };
    let mut xyz = vec![0.0; 3 * n];
    assert_eq!(
        unsafe { epi_tissue_positions(t, xyz.as_mut_ptr(), 3 * n) },
        EPI_OK
    );
    (t, xyz)
}

#[test]
fn positions_far_outside_the_box_are_refused() {
    // set_positions: x = 1e300 was accepted, and the periodic shift sums of the next remesh overflowed.
    let (t, xyz) = lattice();
    unsafe {
        let mut far = xyz.clone();
        far[3 * 5] = 1e300;
        let s = epi_tissue_set_positions(t, far.as_ptr(), far.len());
        assert_eq!(s, EPI_ERR_INVALID_ARGUMENT, "{}", last());
        let m = last();
        assert!(
            m.starts_with("epi_tissue_set_positions: invalid argument: node 5 at (1e300"),
            "{m}"
        );
        assert!(
            m.contains("more than 2^20 box lengths outside the periodic box"),
            "{m}"
        );
        let mut now = vec![0.0; xyz.len()];
        assert_eq!(epi_tissue_positions(t, now.as_mut_ptr(), now.len()), EPI_OK);
        assert_eq!(now, xyz, "unchanged");
        // Far in z is allowed for set_positions (forces on the current connectivity), but no connectivity
        // is built there: remesh and step refuse, and nothing changes.
        let mut high = xyz.clone();
        high[3 * 5 + 2] = 1e45;
        assert_eq!(
            epi_tissue_set_positions(t, high.as_ptr(), high.len()),
            EPI_OK
        );
        assert_eq!(epi_tissue_remesh(t), EPI_ERR_GEOMETRY, "{}", last());
        assert!(
            last().starts_with("epi_tissue_remesh: geometry error: box too small"),
            "{}",
            last()
        );
        assert_eq!(epi_tissue_step(t, 1), EPI_ERR_GEOMETRY, "{}", last());
        let mut time = 1.0;
        assert_eq!(epi_tissue_time(t, &mut time), EPI_OK);
        assert_eq!(time, 0.0);
        assert_eq!(epi_tissue_set_positions(t, xyz.as_ptr(), xyz.len()), EPI_OK);
        assert_eq!(epi_tissue_step(t, 1), EPI_OK, "{}", last());
        epi_tissue_free(t);
    }
}

unsafe extern "C" fn huge(
    _: *mut c_void,
    n: usize,
    _: *const f64,
    _: *const i32,
    _: f64,
    f: *mut f64,
) -> i32 {
    for i in 0..n {
        *f.add(3 * i + 2) = 1e308;
    }
    0
}

#[test]
fn a_step_that_would_move_nodes_beyond_any_connectivity_is_undone() {
    let (t, xyz) = lattice();
    unsafe {
        let mut id = 0;
        assert_eq!(
            epi_tissue_add_force(t, Some(huge), null_mut(), &mut id),
            EPI_OK
        );
        let s = epi_tissue_step(t, 1);
        assert_eq!(s, EPI_ERR_NUMERICAL, "{}", last());
        let m = last();
        // The step's displacement bound (issue 6) refuses it before the extent check would.
        assert!(
            m.starts_with("epi_tissue_step: numerical failure: step 1 of 1: node 0 would move ")
                && m.contains("more than the bound 1.5 CD"),
            "{m}"
        );
        let mut now = vec![0.0; xyz.len()];
        assert_eq!(epi_tissue_positions(t, now.as_mut_ptr(), now.len()), EPI_OK);
        assert_eq!(now, xyz, "the step was undone");
        epi_tissue_free(t);
    }
}
