//! Fuzz target bodies (issue 9), shared by the cargo-fuzz package in `fuzz/` and by `tests/fuzz_corpus.rs`,
//! which replays the committed corpus through the same code in every `cargo test`.
//!
//! Each body decodes arbitrary bytes into calls of the C ABI, exactly as a C host makes them, and panics
//! (which the fuzzer reports as a crash) when the library breaks a promise of its contract: a caught panic
//! (`EPI_ERR_PANIC`), a failure without a message naming the function, a failed call that changed the
//! tissue or the parameters, an accepted input that does not read back, or a non-finite position. Not part
//! of the C ABI (no C symbols); hidden from the documentation.
#![allow(clippy::missing_panics_doc)]

use std::ffi::{c_void, CStr, CString};
use std::ptr::{null, null_mut};

use super::*;
use crate::scene::file::Scene;

/// A cursor over the fuzzer's bytes; reads past the end give zeros.
struct Input<'a> {
    d: &'a [u8],
    at: usize,
}

impl<'a> Input<'a> {
    fn new(d: &'a [u8]) -> Self {
        Input { d, at: 0 }
    }
    fn done(&self) -> bool {
        self.at >= self.d.len()
    }
    fn u8(&mut self) -> u8 {
        let v = self.d.get(self.at).copied().unwrap_or(0);
        self.at += 1;
        v
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes([self.u8(), self.u8(), self.u8(), self.u8()])
    }
    fn u64(&mut self) -> u64 {
        (self.u32() as u64) | ((self.u32() as u64) << 32)
    }
    /// Mostly values in `[lo, hi)`, sometimes the special values that break careless code.
    fn f64_in(&mut self, lo: f64, hi: f64) -> f64 {
        match self.u8() {
            0..=215 => lo + (hi - lo) * (self.u32() as f64 / 4_294_967_296.0),
            216 => f64::NAN,
            217 => f64::INFINITY,
            218 => f64::NEG_INFINITY,
            219 => 0.0,
            220 => -0.0,
            221 => f64::MAX,
            222 => f64::MIN_POSITIVE,
            223 => 5e-324,
            224 => -1.0,
            225 => 1e300,
            226 => hi,
            227 => lo,
            _ => f64::from_bits(self.u64()),
        }
    }
    /// A NUL-free string of at most `max` bytes.
    fn text(&mut self, max: usize) -> CString {
        let n = (self.u8() as usize) % (max + 1);
        let bytes: Vec<u8> = (0..n).map(|_| self.u8()).filter(|b| *b != 0).collect();
        CString::new(bytes).unwrap_or_default()
    }
}

fn last_error() -> String {
    // SAFETY: epi_last_error returns a valid NUL-terminated string of this thread.
    unsafe { CStr::from_ptr(epi_last_error()) }
        .to_string_lossy()
        .into_owned()
}

/// The status contract of every call: no panic escaped into a status, and a failure names the function.
#[track_caller]
fn check_status(func: &str, s: epi_status) {
    assert!(
        (EPI_OK..=EPI_ERR_PANIC).contains(&s),
        "{func}: status {s} is not a code"
    );
    assert_ne!(s, EPI_ERR_PANIC, "{func} panicked: {}", last_error());
    if s != EPI_OK {
        let m = last_error();
        assert!(
            m.starts_with(&format!("{func}: ")) && m.len() > func.len() + 8,
            "{func} failed ({s}) without a message naming it: {m:?}"
        );
    }
}

const PARAM_NAMES: [&str; 21] = [
    "k",
    "p_same",
    "p_diff",
    "nu",
    "cutoff",
    "k_ghost",
    "rest_length",
    "alpha",
    "beta",
    "dt",
    "division_separation",
    "growth_time",
    "cycle_min",
    "cycle_max",
    "apoptosis_duration",
    "min_death_age",
    "critical_area",
    "proliferative_half_width",
    "migratory_half_width",
    "z_gap",
    "no_such_parameter",
];

const OPTION_NAMES_LIST: [&str; 8] = [
    "proliferation",
    "renewal",
    "anoikis",
    "density_death",
    "z_anchor",
    "pin",
    "pin_height",
    "bogus",
];

/// A parameter name: mostly a real one, sometimes arbitrary bytes.
fn param_name(inp: &mut Input) -> CString {
    let b = inp.u8();
    if b < 230 {
        CString::new(PARAM_NAMES[b as usize % PARAM_NAMES.len()]).unwrap_or_default()
    } else {
        inp.text(24)
    }
}

fn params_bits(p: &Params) -> Vec<u64> {
    p.to_values().iter().map(|v| v.to_bits()).collect()
}

/// `epi_params_set` / `epi_params_get` with arbitrary names and values, several in a row: a refused set
/// leaves the struct exactly as it was, an accepted one reads back bit for bit and leaves a valid set.
pub fn params_set(data: &[u8]) {
    let mut inp = Input::new(data);
    let mut p = DEFAULT_PARAMS;
    while !inp.done() {
        let name = param_name(&mut inp);
        let value = match inp.u8() % 4 {
            0 => inp.f64_in(0.0, 2.0),
            1 => inp.f64_in(-1.0, 20.0),
            2 => inp.f64_in(0.0, 1e-2),
            _ => f64::from_bits(inp.u64()),
        };
        let before = params_bits(&p);
        // SAFETY: valid pointers to a live struct and a NUL-terminated name.
        let s = unsafe { epi_params_set(&mut p, name.as_ptr(), value) };
        check_status("epi_params_set", s);
        if s == EPI_OK {
            let mut back = f64::NAN;
            // SAFETY: as above.
            let g = unsafe { epi_params_get(&p, name.as_ptr(), &mut back) };
            check_status("epi_params_get", g);
            assert_eq!(g, EPI_OK);
            assert_eq!(back.to_bits(), value.to_bits(), "{name:?} read back");
            assert!(
                p.validate().is_ok(),
                "an accepted set left invalid parameters"
            );
        } else {
            assert_eq!(
                params_bits(&p),
                before,
                "a refused set changed the parameters"
            );
        }
    }
}

/// Parameters: NULL (defaults), or the defaults with up to three fields set by name (refusals ignored).
fn params_from(inp: &mut Input) -> Option<Params> {
    if inp.u8() % 2 == 0 {
        return None;
    }
    let mut p = DEFAULT_PARAMS;
    for _ in 0..inp.u8() % 4 {
        let name = param_name(inp);
        let v = inp.f64_in(0.0, 3.0);
        // SAFETY: valid pointers.
        let s = unsafe { epi_params_set(&mut p, name.as_ptr(), v) };
        check_status("epi_params_set", s);
    }
    Some(p)
}

/// `epi_tissue_new` with arbitrary node arrays, kinds, box and parameters (NULL pointers included): a
/// refusal writes no handle; an accepted tissue has the nodes it was given and finite model forces or a
/// clean numerical/geometry error.
pub fn tissue_new(data: &[u8]) {
    let mut inp = Input::new(data);
    let n = (inp.u8() % 49) as usize;
    let box_x = inp.f64_in(0.0, 12.0);
    let box_y = inp.f64_in(0.0, 12.0);
    let zmax = inp.f64_in(0.0, 6.0);
    let mut xyz = Vec::with_capacity(3 * n);
    let mut kinds = Vec::with_capacity(n);
    for _ in 0..n {
        // Snapped to a grid sometimes, so that ties and coincident nodes happen.
        let snap = inp.u8() % 3 == 0;
        for (d, hi) in [box_x, box_y, zmax].into_iter().enumerate() {
            let hi = if hi.is_finite() && hi > 0.0 { hi } else { 1.0 };
            let v = inp.f64_in(if d == 2 { -1.0 } else { 0.0 }, hi);
            xyz.push(if snap { (v * 2.0).round() / 2.0 } else { v });
        }
        let k = inp.u8();
        kinds.push(if k < 250 {
            (k % 3) as i32
        } else {
            k as i32 - 252
        });
    }
    let params = params_from(&mut inp);
    let seed = inp.u64();
    let flags = inp.u8();
    let xyz_p = if flags & 1 == 1 && flags > 200 {
        null()
    } else {
        xyz.as_ptr()
    };
    let kinds_p = if flags & 2 == 2 && flags > 200 {
        null()
    } else {
        kinds.as_ptr()
    };
    let params_p = params.as_ref().map_or(null(), |p| p as *const Params);
    let mut t: *mut epi_tissue = null_mut();
    // SAFETY: the arrays hold 3n and n elements (or are NULL), and every pointer is valid.
    let s = unsafe { epi_tissue_new(n, xyz_p, kinds_p, box_x, box_y, params_p, seed, &mut t) };
    check_status("epi_tissue_new", s);
    if s != EPI_OK {
        assert!(t.is_null(), "a refused creation wrote a handle");
        return;
    }
    assert!(!t.is_null());
    // SAFETY: t is a live tissue from epi_tissue_new; buffers are sized as passed.
    unsafe {
        assert_eq!(epi_tissue_len(t), n);
        let mut k = vec![-1i32; n];
        assert_eq!(epi_tissue_kinds(t, k.as_mut_ptr(), n), EPI_OK);
        assert_eq!(k, kinds, "kinds read back");
        let mut back = vec![0.0; 3 * n];
        assert_eq!(epi_tissue_positions(t, back.as_mut_ptr(), 3 * n), EPI_OK);
        assert!(
            back.iter().all(|v| v.is_finite()),
            "accepted non-finite positions"
        );
        let mut f = vec![0.0; 3 * n];
        let s = epi_tissue_forces(t, f.as_mut_ptr(), 3 * n);
        check_status("epi_tissue_forces", s);
        if s == EPI_OK {
            assert!(
                f.iter().all(|v| v.is_finite()),
                "non-finite force returned as OK"
            );
        }
        let mut needed = 0usize;
        check_status(
            "epi_tissue_edges",
            epi_tissue_edges(t, null_mut(), 0, &mut needed),
        );
        check_status("epi_tissue_step", epi_tissue_step(t, 1));
        let m = 3 * epi_tissue_len(t);
        let mut after = vec![0.0; m];
        assert_eq!(epi_tissue_positions(t, after.as_mut_ptr(), m), EPI_OK);
        assert!(
            after.iter().all(|v| v.is_finite()),
            "a step gave non-finite positions"
        );
        epi_tissue_free(t);
    }
}

/// A small perturbed lattice for the targets that need a tissue.
fn small_lattice(inp: &mut Input) -> *mut epi_tissue {
    let perturb = [
        inp.f64_in(0.0, 0.25),
        inp.f64_in(0.0, 0.25),
        inp.f64_in(0.0, 0.25),
    ];
    let perturb = perturb.map(|v| {
        if v.is_finite() && (0.0..0.3).contains(&v) {
            v
        } else {
            0.1
        }
    });
    let nx = 3 + (inp.u8() % 3) as u32;
    let ny = 2 * (2 + (inp.u8() % 2) as u32);
    let mut t = null_mut();
    // SAFETY: valid pointers.
    let s = unsafe {
        epi_tissue_new_lattice(nx, ny, 2, 1, perturb.as_ptr(), null(), inp.u64(), &mut t)
    };
    assert_eq!(s, EPI_OK, "the fuzz lattice: {}", last_error());
    t
}

/// Time, positions, kinds, ids and options as bits: what "a failed call changes nothing" compares.
fn snapshot(t: *const epi_tissue) -> Vec<u64> {
    // SAFETY: t is live; buffers are sized from epi_tissue_len.
    unsafe {
        let n = epi_tissue_len(t);
        let mut v = Vec::new();
        let mut time = 0.0;
        assert_eq!(epi_tissue_time(t, &mut time), EPI_OK);
        v.push(time.to_bits());
        let mut xyz = vec![0.0; 3 * n];
        assert_eq!(epi_tissue_positions(t, xyz.as_mut_ptr(), 3 * n), EPI_OK);
        v.extend(xyz.iter().map(|x| x.to_bits()));
        let mut ids = vec![0u64; n];
        assert_eq!(epi_tissue_ids(t, ids.as_mut_ptr(), n), EPI_OK);
        v.extend(ids);
        for name in OPTION_NAMES_LIST.iter().take(7) {
            let c = CString::new(*name).unwrap_or_default();
            let mut o = 0.0;
            assert_eq!(epi_tissue_get_option(t, c.as_ptr(), &mut o), EPI_OK);
            v.push(o.to_bits());
        }
        let mut needed = 0usize;
        assert_eq!(
            epi_tissue_edges(t as *mut _, null_mut(), 0, &mut needed),
            EPI_OK
        );
        v.push(needed as u64);
        v
    }
}

/// Positions of `t` moved by arbitrary amounts (and sometimes made non-finite or coincident).
fn moved_positions(t: *const epi_tissue, inp: &mut Input) -> Vec<f64> {
    // SAFETY: t is live.
    let n = unsafe { epi_tissue_len(t) };
    let mut xyz = vec![0.0; 3 * n];
    // SAFETY: buffer of 3n.
    assert_eq!(
        unsafe { epi_tissue_positions(t, xyz.as_mut_ptr(), 3 * n) },
        EPI_OK
    );
    let scale = inp.f64_in(0.0, 0.5);
    for _ in 0..(inp.u8() % 16) {
        let i = inp.u32() as usize % (3 * n).max(1);
        match inp.u8() % 8 {
            0 if n > 1 => {
                // Make node i/3 coincide with another.
                let (a, b) = (i / 3, inp.u32() as usize % n);
                for d in 0..3 {
                    xyz[3 * a + d] = xyz[3 * b + d];
                }
            }
            1 => xyz[i] = inp.f64_in(-100.0, 100.0),
            _ => xyz[i] += scale * (inp.u8() as f64 / 127.5 - 1.0),
        }
    }
    xyz
}

/// `epi_tissue_set_positions` with arbitrary arrays and lengths, then the evaluations on them: a refused
/// call changes nothing; an accepted one reads back bit for bit; remesh failures keep the connectivity.
pub fn set_positions(data: &[u8]) {
    let mut inp = Input::new(data);
    let t = small_lattice(&mut inp);
    // SAFETY: t is live; every buffer passed is at least as long as the length passed with it.
    unsafe {
        let n = epi_tissue_len(t);
        while !inp.done() {
            let xyz = moved_positions(t, &mut inp);
            let len = match inp.u8() % 8 {
                0 => inp.u32() as usize % (3 * n + 2),
                _ => 3 * n,
            };
            let p = if inp.u8() == 255 {
                null()
            } else {
                xyz.as_ptr()
            };
            let buf_len = len.min(xyz.len());
            let before = snapshot(t);
            let s = epi_tissue_set_positions(t, p, buf_len);
            check_status("epi_tissue_set_positions", s);
            if s != EPI_OK {
                assert_eq!(
                    snapshot(t),
                    before,
                    "a refused set_positions changed the tissue"
                );
                continue;
            }
            let mut back = vec![0.0; 3 * n];
            assert_eq!(epi_tissue_positions(t, back.as_mut_ptr(), 3 * n), EPI_OK);
            assert!(
                back.iter()
                    .zip(&xyz)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "positions do not read back"
            );
            let (mut us, mut ub) = (0.0, 0.0);
            let s = epi_tissue_energy(t, &mut us, &mut ub);
            check_status("epi_tissue_energy", s);
            let mut f = vec![0.0; 3 * n];
            let s = epi_tissue_forces(t, f.as_mut_ptr(), 3 * n);
            check_status("epi_tissue_forces", s);
            if s == EPI_OK {
                assert!(
                    f.iter().all(|v| v.is_finite()),
                    "non-finite force returned as OK"
                );
            }
            let (mut g, mut a) = (vec![0.0; n], vec![0.0; n]);
            check_status(
                "epi_tissue_curvature",
                epi_tissue_curvature(t, g.as_mut_ptr(), a.as_mut_ptr(), n),
            );
            if inp.u8() % 2 == 0 {
                let before = snapshot(t);
                let s = epi_tissue_remesh(t);
                check_status("epi_tissue_remesh", s);
                if s != EPI_OK {
                    assert_eq!(snapshot(t), before, "a refused remesh changed the tissue");
                }
            }
        }
        epi_tissue_free(t);
    }
}

// ---- canned user forces for the call-sequence target --------------------------------------------------

unsafe extern "C" fn force_const(
    _u: *mut c_void,
    n: usize,
    _x: *const f64,
    _k: *const i32,
    _t: f64,
    f: *mut f64,
) -> i32 {
    let f = std::slice::from_raw_parts_mut(f, 3 * n);
    f.iter_mut().step_by(3).for_each(|v| *v = 0.3);
    0
}

unsafe extern "C" fn force_nan(
    _u: *mut c_void,
    n: usize,
    _x: *const f64,
    _k: *const i32,
    _t: f64,
    f: *mut f64,
) -> i32 {
    if n > 0 {
        *f.add(3 * (n - 1) + 2) = f64::NAN;
    }
    0
}

unsafe extern "C" fn force_huge(
    _u: *mut c_void,
    n: usize,
    _x: *const f64,
    _k: *const i32,
    _t: f64,
    f: *mut f64,
) -> i32 {
    if n > 0 {
        *f = 1e308;
    }
    0
}

unsafe extern "C" fn force_fail(
    _u: *mut c_void,
    _n: usize,
    _x: *const f64,
    _k: *const i32,
    _t: f64,
    _f: *mut f64,
) -> i32 {
    -3
}

/// A pull towards `z = *user` on epithelial nodes (reads the positions and the user pointer).
unsafe extern "C" fn force_pull(
    user: *mut c_void,
    n: usize,
    x: *const f64,
    k: *const i32,
    _t: f64,
    f: *mut f64,
) -> i32 {
    let z0 = *(user as *const f64);
    let (x, k, f) = (
        std::slice::from_raw_parts(x, 3 * n),
        std::slice::from_raw_parts(k, n),
        std::slice::from_raw_parts_mut(f, 3 * n),
    );
    for ((fi, xi), ki) in f.chunks_exact_mut(3).zip(x.chunks_exact(3)).zip(k) {
        if *ki == EPI_EPITHELIAL {
            fi[2] = z0 - xi[2];
        }
    }
    0
}

static PULL_HEIGHT: f64 = 0.8;

type ForceFn =
    unsafe extern "C" fn(*mut c_void, usize, *const f64, *const i32, f64, *mut f64) -> i32;
const FORCES: [ForceFn; 5] = [force_const, force_nan, force_huge, force_fail, force_pull];

/// A sequence of calls on one tissue: steps, user forces added and removed, remeshes, options, moves, all
/// queries with exact, short, empty and NULL buffers, and a checkpoint round trip. After every call: no
/// panic, a named message on failure, finite positions; refused options, removals, moves and remeshes
/// change nothing; a failed step keeps time within the call's range.
pub fn call_sequence(data: &[u8]) {
    let mut inp = Input::new(data);
    let t = small_lattice(&mut inp);
    let mut ids: Vec<u32> = Vec::new();
    let mut steps_left = 12u64; // a step costs ~100 ms under ASan + coverage: keep inputs fast
                                // SAFETY: t is live until the final free; buffers are at least the lengths passed with them.
    unsafe {
        let mut ops = 0;
        while !inp.done() && ops < 48 {
            ops += 1;
            let n = epi_tissue_len(t);
            match inp.u8() % 12 {
                0 | 1 => {
                    let k = (inp.u8() % 4) as u64;
                    let k = k.min(steps_left);
                    steps_left -= k;
                    let mut t0 = 0.0;
                    epi_tissue_time(t, &mut t0);
                    let s = epi_tissue_step(t, k);
                    check_status("epi_tissue_step", s);
                    let mut t1 = 0.0;
                    epi_tissue_time(t, &mut t1);
                    assert!(t1 >= t0, "time went back");
                }
                2 => {
                    let which = inp.u8() as usize % (FORCES.len() + 1);
                    let f = FORCES.get(which).copied();
                    let mut id = 0u32;
                    let user = &PULL_HEIGHT as *const f64 as *mut c_void;
                    let s = epi_tissue_add_force(t, f, user, &mut id);
                    check_status("epi_tissue_add_force", s);
                    if s == EPI_OK {
                        ids.push(id);
                    } else {
                        assert!(f.is_none());
                    }
                }
                3 => {
                    let id = match inp.u8() % 3 {
                        0 => inp.u32(),
                        _ if !ids.is_empty() => ids.remove(inp.u8() as usize % ids.len()),
                        _ => 0,
                    };
                    let before = snapshot(t);
                    let s = epi_tissue_remove_force(t, id);
                    check_status("epi_tissue_remove_force", s);
                    if s != EPI_OK {
                        assert_eq!(snapshot(t), before);
                    }
                }
                4 => {
                    let before = snapshot(t);
                    let s = epi_tissue_remesh(t);
                    check_status("epi_tissue_remesh", s);
                    if s != EPI_OK {
                        assert_eq!(snapshot(t), before);
                    }
                }
                5 => {
                    let name = if inp.u8() < 240 {
                        CString::new(OPTION_NAMES_LIST[inp.u8() as usize % 8]).unwrap_or_default()
                    } else {
                        inp.text(16)
                    };
                    let v = match inp.u8() % 3 {
                        0 => (inp.u8() % 4) as f64,
                        1 => inp.f64_in(-1.0, 3.0),
                        _ => f64::from_bits(inp.u64()),
                    };
                    let before = snapshot(t);
                    let s = epi_tissue_set_option(t, name.as_ptr(), v);
                    check_status("epi_tissue_set_option", s);
                    if s != EPI_OK {
                        assert_eq!(snapshot(t), before, "a refused option changed the tissue");
                    }
                }
                6 => {
                    let xyz = moved_positions(t, &mut inp);
                    let before = snapshot(t);
                    let s = epi_tissue_set_positions(t, xyz.as_ptr(), xyz.len());
                    check_status("epi_tissue_set_positions", s);
                    if s != EPI_OK {
                        assert_eq!(snapshot(t), before);
                    }
                }
                7 => {
                    // Edges, shifts and surface with len 0, short, exact, and NULL buffers.
                    let mut needed = usize::MAX;
                    assert_eq!(epi_tissue_edges(t, null_mut(), 0, &mut needed), EPI_OK);
                    let len = match inp.u8() % 3 {
                        0 => needed,
                        1 => needed.saturating_sub(1 + inp.u8() as usize),
                        _ => needed + 3,
                    };
                    let mut buf = vec![u32::MAX; len];
                    let p = if inp.u8() == 0 {
                        null_mut()
                    } else {
                        buf.as_mut_ptr()
                    };
                    let s = epi_tissue_edges(t, p, len, null_mut());
                    check_status("epi_tissue_edges", s);
                    if s == EPI_OK && len >= needed && !p.is_null() {
                        assert!(buf[..needed].iter().all(|&v| (v as usize) < n));
                    }
                    let mut sh = vec![0i32; len];
                    check_status(
                        "epi_tissue_edge_shifts",
                        epi_tissue_edge_shifts(t, sh.as_mut_ptr(), len, &mut needed),
                    );
                    let mut tn = 0usize;
                    assert_eq!(epi_tissue_surface(t, null_mut(), 0, &mut tn), EPI_OK);
                    let mut tris = vec![0u32; tn];
                    assert_eq!(
                        epi_tissue_surface(t, tris.as_mut_ptr(), tn, null_mut()),
                        EPI_OK
                    );
                    assert!(tris.iter().all(|&v| (v as usize) < n));
                }
                8 => {
                    let len = match inp.u8() % 3 {
                        0 => n,
                        1 => n.saturating_sub(1),
                        _ => inp.u8() as usize,
                    };
                    let mut a = vec![0.0; 3 * len.max(n)];
                    let mut b = vec![0.0; len.max(n)];
                    let mut s32 = vec![0i32; len.max(n)];
                    let mut u = vec![0u64; len.max(n)];
                    check_status(
                        "epi_tissue_positions",
                        epi_tissue_positions(t, a.as_mut_ptr(), len),
                    );
                    check_status(
                        "epi_tissue_forces",
                        epi_tissue_forces(t, a.as_mut_ptr(), 3 * len),
                    );
                    check_status(
                        "epi_tissue_curvature",
                        epi_tissue_curvature(t, a.as_mut_ptr(), b.as_mut_ptr(), len),
                    );
                    check_status(
                        "epi_tissue_kinds",
                        epi_tissue_kinds(t, s32.as_mut_ptr(), len),
                    );
                    check_status(
                        "epi_tissue_states",
                        epi_tissue_states(t, s32.as_mut_ptr(), len),
                    );
                    check_status("epi_tissue_ages", epi_tissue_ages(t, b.as_mut_ptr(), len));
                    check_status("epi_tissue_ids", epi_tissue_ids(t, u.as_mut_ptr(), len));
                    let (mut us, mut ub) = (0.0, 0.0);
                    check_status("epi_tissue_energy", epi_tissue_energy(t, &mut us, &mut ub));
                    let mut e = EventCounts::default();
                    assert_eq!(epi_tissue_events(t, &mut e), EPI_OK);
                }
                9 => {
                    let name =
                        CString::new(OPTION_NAMES_LIST[inp.u8() as usize % 8]).unwrap_or_default();
                    let mut v = 0.0;
                    check_status(
                        "epi_tissue_get_option",
                        epi_tissue_get_option(t, name.as_ptr(), &mut v),
                    );
                }
                10 => {
                    // NULL tissue to every kind of call.
                    check_status("epi_tissue_step", epi_tissue_step(null_mut(), 1));
                    check_status("epi_tissue_remesh", epi_tissue_remesh(null_mut()));
                    assert_eq!(epi_tissue_len(null()), 0);
                }
                _ => {
                    if inp.u8() % 4 == 0 {
                        checkpoint_round_trip(t);
                    }
                }
            }
            let n = epi_tissue_len(t);
            let mut xyz = vec![0.0; 3 * n];
            assert_eq!(epi_tissue_positions(t, xyz.as_mut_ptr(), 3 * n), EPI_OK);
            assert!(xyz.iter().all(|v| v.is_finite()), "a non-finite position");
        }
        epi_tissue_free(t);
    }
}

/// Saves `t`, loads it back, and checks the copy is the same tissue.
unsafe fn checkpoint_round_trip(t: *mut epi_tissue) {
    let path = std::env::temp_dir().join(format!("epithelium-fuzz-{}.ckpt", std::process::id()));
    let c = CString::new(path.to_string_lossy().into_owned()).unwrap_or_default();
    let s = epi_tissue_save(t, c.as_ptr());
    check_status("epi_tissue_save", s);
    if s != EPI_OK {
        return;
    }
    let mut u = null_mut();
    let s = epi_tissue_load(c.as_ptr(), &mut u);
    check_status("epi_tissue_load", s);
    assert_eq!(s, EPI_OK, "a saved tissue does not load: {}", last_error());
    // Everything but the edge count (the last entry): loading remeshes, and a tissue moved by
    // epi_tissue_set_positions since its last remesh has a connectivity of older positions.
    let (a, b) = (snapshot(u), snapshot(t));
    assert_eq!(
        a[..a.len() - 1],
        b[..b.len() - 1],
        "the loaded tissue differs"
    );
    epi_tissue_free(u);
    let _ = std::fs::remove_file(&path);
}

/// The scene parser on arbitrary text: no panic; an accepted scene has variants with valid parameters, and
/// a small one builds its model.
pub fn scene_parse(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let Ok(scene) = Scene::parse(&text, "fuzz.toml") else {
        return;
    };
    assert!(!scene.variants.is_empty(), "a scene without variants");
    for v in &scene.variants {
        assert!(
            v.params.validate().is_ok(),
            "variant {} has invalid parameters",
            v.name
        );
    }
    let s = scene.size;
    let nodes = s.nx as u64 * s.ny as u64 * (s.nz as u64 + 2 * s.ng as u64);
    if nodes <= 400 {
        if let Ok(mut m) = crate::scene::run::build_model(&scene, &scene.variants[0], scene.seed) {
            let _ = m.step(1);
            assert!(m
                .tissue()
                .positions()
                .iter()
                .flatten()
                .all(|v| v.is_finite()));
        }
    }
}

/// A fuzz target body.
pub type Target = fn(&[u8]);

/// The targets by name, for the corpus replay.
pub const TARGETS: [(&str, Target); 5] = [
    ("tissue_new", tissue_new),
    ("set_positions", set_positions),
    ("params_set", params_set),
    ("call_sequence", call_sequence),
    ("scene_parse", scene_parse),
];
