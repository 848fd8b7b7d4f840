//! The calibration element of the paper's supplement ("Bending force calibration"), used there to choose
//! `alpha` and `rho`.
//!
//! ```text
//! centre  r_0 = (0, 0, dz),   neighbours  r_m = (C cos(m pi/3), C sin(m pi/3), 0),  m = 1..6
//! triangles (r_0, r_m, r_(m+1))                                   the fan of six around the centre
//! F_interaction = sum_m k (|r_m - r_0| - 1) (r_m - r_0)/|r_m - r_0|          (p = 1, s = 1, no cutoff)
//! F_bending     = -grad_0 [beta |G_0|^alpha],   beta = rho k
//!               = a grad_0 phi_0 + b grad_0 A_0,  a = alpha beta sgn(G_0)|G_0|^(alpha-1) / A_0,  b = a G_0
//! F_supplement  = a grad_0 phi_0 - b grad_0 A_0                          (the supplement's printed formula)
//! net           = |F_interaction| - |F_bending|
//! ```
//! A hexagonal element of unit spacing compressed by `C` in x and y, with the centre raised by `dz`.
//!
//! **What is summed.** As in the supplement, the bending force on the centre `i = 0` is the sum over
//! `j in N^E_i` reduced to `j = i`: only the centre's own curvature `G_0` (computed from its closed fan of
//! six triangles) enters. The six outer vertices have open fans of two triangles, whose "curvature" is
//! not a surface property, so their terms `beta grad_0 |G_m|^alpha` are left out; in a closed sheet they
//! would add to the force on the centre. `F_bending` here is the exact gradient of `beta |G_0|^alpha` with
//! respect to the centre (checked against finite differences in the tests).
//!
//! **The supplement's formula.** It writes the bracket as `(A_j grad phi_j - (2 pi - phi_j) grad A_j) /
//! A_j^2`, while the descent direction `-grad G_j` is `(A_j grad phi_j + K_j grad A_j) / A_j^2`: the area
//! term has the wrong sign (MODEL.md). Its leading sign is also such that, taken literally, the angle term
//! would push a raised centre up, against the supplement's own statement that bending acts downwards;
//! since the calibration compares magnitudes, only the relative sign of the two terms matters, and
//! `F_supplement` above keeps the exact angle term with the area term flipped. (The published code also
//! divided the area gradient by a running partial sum of areas; that cannot be reconstructed from the
//! paper and is not modelled.) With the flipped sign the two terms add instead of partly cancelling, so
//! the supplement's bending force is the larger one.
//!
//! Signs: for `C < 1` and `dz > 0` the springs are compressed and push the centre up, bending pulls it down,
//! and `net > 0` means the element buckles further, `net < 0` that it flattens; the zero contour of `net` in
//! the `(C, dz)` plane is the height at which the centre comes to rest when it alone moves. Where the
//! springs are stretched (`C^2 + dz^2 > 1`, e.g. `C >= 1`) both forces point down and the difference of
//! magnitudes no longer says which way the centre moves: the signed z components are returned for that.
//!
//! Measured with these formulas (tests): for `alpha = 1.01` bending wins at every height from `1e-6` to
//! `0.3` for `C` in {0.8, 0.9} (the contour, near `(1 - C)^50`-scale heights, is effectively flat); for
//! `alpha = 1.25` the contour sits at `dz* = 0.030 / 0.019` (`rho = 0.2`, `C = 0.8 / 0.9`) and for
//! `alpha = 1.5` at `0.083 / 0.073`, higher still for `rho = 0.1`; at `C = 1` the element always flattens.
//! Near flat the supplement's formula differs from the exact one only at order `dz^2` relative (the area
//! term `K grad A` is `O(dz^3)` against `A grad phi = O(dz)`), so its wrong sign hardly moves the contour.

use super::bending::{
    add_curvature_gradients, angle_sums_and_areas, BendingForm, BendingLaw, BendingParams,
};
use super::spring::{spring_forces, SpringParams};
use super::{check_len, ForceError, NodeKind};
use crate::geometry::{norm, PeriodicBox, PeriodicEdge, PeriodicTriangle, Vec3};
use std::f64::consts::PI;

/// Parameters of the calibration: spring constant `k`, exponent `alpha`, ratio `rho` (`beta = rho k`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationParams {
    pub k: f64,
    pub alpha: f64,
    pub rho: f64,
}

impl Default for CalibrationParams {
    fn default() -> Self {
        CalibrationParams {
            k: 20.0,
            alpha: 1.01,
            rho: 0.2,
        }
    }
}

/// The forces on the centre of the element at one `(C, dz)`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct CalibrationPoint {
    pub c: f64,
    pub dz: f64,
    /// `|F_interaction|`.
    pub interaction: f64,
    /// `|F_bending|`, exact.
    pub bending: f64,
    /// `|F_interaction| - |F_bending|`.
    pub net: f64,
    /// `|F_supplement|`, the supplement's formula (area term sign flipped).
    pub bending_supplement: f64,
    /// `|F_interaction| - |F_supplement|`.
    pub net_supplement: f64,
    /// z components (up is positive): by symmetry the in-plane components vanish.
    pub interaction_z: f64,
    pub bending_z: f64,
    pub bending_supplement_z: f64,
    /// The centre's curvature `G_0` and area `A_0`.
    pub g: f64,
    pub area: f64,
}

/// The element's seven nodes (centre first) and its fan of six triangles.
pub fn element(c: f64, dz: f64) -> ([Vec3; 7], [PeriodicTriangle; 6]) {
    let r = std::array::from_fn(|m| {
        if m == 0 {
            [0.0, 0.0, dz]
        } else {
            let t = m as f64 * PI / 3.0;
            [c * t.cos(), c * t.sin(), 0.0]
        }
    });
    let tris = std::array::from_fn(|m| PeriodicTriangle {
        v: [0, (m + 1) as u32, ((m + 1) % 6 + 1) as u32],
        shift: [[0, 0]; 3],
    });
    (r, tris)
}

/// The forces on the centre of the element compressed by `c` with the centre raised by `dz` (see the module
/// doc). Errors: invalid parameters (`k >= 0`, `alpha >= 1`, `rho` finite), a degenerate element
/// (`c = 0`).
pub fn calibration_element(
    c: f64,
    dz: f64,
    params: &CalibrationParams,
) -> Result<CalibrationPoint, ForceError> {
    let (r, tris) = element(c, dz);
    // No periodicity: every shift is zero, the box only has to exist.
    let bx = PeriodicBox::new(1.0, 1.0);

    let springs = SpringParams {
        k: params.k,
        p_same: 1.0,
        p_diff: 1.0,
        cutoff: f64::INFINITY,
        k_ghost: 0.0,
    };
    let kinds = [NodeKind::Epithelial; 7];
    let edges: [PeriodicEdge; 6] = std::array::from_fn(|m| PeriodicEdge {
        i: 0,
        j: (m + 1) as u32,
        shift: [0, 0],
    });
    let rest = [1.0; 6];
    let mut f_int = [[0.0; 3]; 7];
    spring_forces(&r, &bx, &kinds, &edges, &rest, &springs, &mut f_int)?;

    let bending = BendingParams {
        beta: params.rho * params.k,
        alpha: params.alpha,
        law: BendingLaw::Power,
        form: BendingForm::Exact,
    };
    bending.validate()?;
    let (mut phi, mut area) = ([0.0; 7], [0.0; 7]);
    angle_sums_and_areas(&r, &bx, &tris, &mut phi, &mut area)?;
    let g = (2.0 * PI - phi[0]) / area[0];
    let a = bending.energy_derivative(g) / area[0];
    let b = a * g;
    let mut coef = [[0.0; 2]; 7];
    coef[0] = [a, b];
    let mut f_bend = [[0.0; 3]; 7];
    add_curvature_gradients(&r, &bx, &tris, &coef, &mut f_bend)?;
    coef[0] = [a, -b];
    let mut f_supp = [[0.0; 3]; 7];
    add_curvature_gradients(&r, &bx, &tris, &coef, &mut f_supp)?;

    let interaction = norm(f_int[0]);
    let bend = norm(f_bend[0]);
    let supp = norm(f_supp[0]);
    Ok(CalibrationPoint {
        c,
        dz,
        interaction,
        bending: bend,
        net: interaction - bend,
        bending_supplement: supp,
        net_supplement: interaction - supp,
        interaction_z: f_int[0][2],
        bending_z: f_bend[0][2],
        bending_supplement_z: f_supp[0][2],
        g,
        area: area[0],
    })
}

/// Evaluates [`calibration_element`] over the grid `cs x dzs` into `out`, row-major:
/// `out[i * dzs.len() + j]` is `(cs[i], dzs[j])`. Stops at the first error.
pub fn calibration_grid(
    cs: &[f64],
    dzs: &[f64],
    params: &CalibrationParams,
    out: &mut [CalibrationPoint],
) -> Result<(), ForceError> {
    check_len("out", out.len(), cs.len() * dzs.len())?;
    for (i, &c) in cs.iter().enumerate() {
        for (j, &dz) in dzs.iter().enumerate() {
            out[i * dzs.len() + j] = calibration_element(c, dz, params)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::forces::test_support::fd_forces;

    const ALPHAS: [f64; 3] = [1.01, 1.25, 1.5];
    const RHOS: [f64; 2] = [0.1, 0.2];

    fn at(c: f64, dz: f64, alpha: f64, rho: f64) -> CalibrationPoint {
        calibration_element(
            c,
            dz,
            &CalibrationParams {
                k: 20.0,
                alpha,
                rho,
            },
        )
        .unwrap()
    }

    #[test]
    fn flat_uncompressed_element_feels_nothing() {
        for alpha in ALPHAS {
            for rho in RHOS {
                let q = at(1.0, 0.0, alpha, rho);
                println!(
                    "C = 1, dz = 0, alpha {alpha}: {:.1e} {:.1e} {:.1e} (G = {:.1e})",
                    q.interaction, q.bending, q.bending_supplement, q.g
                );
                assert!(q.interaction < 1e-12 && q.bending < 1e-12 && q.bending_supplement < 1e-12);
                assert!(q.g.abs() < 1e-12 && (q.area - 3f64.sqrt() / 2.0).abs() < 1e-14);
            }
        }
        // Either deformation alone does produce a force: the check above could fail.
        assert!(at(0.9, 0.0, 1.01, 0.2).interaction < 1e-12); // in-plane compression balances by symmetry
        assert!(at(1.0, 0.1, 1.01, 0.2).bending > 1.0);
        assert!(at(0.9, 0.1, 1.01, 0.2).interaction > 1.0);
    }

    #[test]
    fn element_forces_match_finite_differences_of_the_centre_energy() {
        let h = 1e-6;
        for (c, dz, alpha) in [
            (0.9, 0.2, 1.01),
            (1.0, 0.5, 1.25),
            (0.8, 0.05, 1.5),
            (0.95, -0.3, 1.01),
        ] {
            let p = CalibrationParams {
                k: 20.0,
                alpha,
                rho: 0.2,
            };
            let q = calibration_element(c, dz, &p).unwrap();
            let (r, tris) = element(c, dz);
            let bx = PeriodicBox::new(1.0, 1.0);
            let beta = p.rho * p.k;
            let bend = |x: &[Vec3]| {
                let (mut phi, mut a) = ([0.0; 7], [0.0; 7]);
                angle_sums_and_areas(x, &bx, &tris, &mut phi, &mut a).unwrap();
                beta * ((2.0 * PI - phi[0]) / a[0]).abs().powf(alpha)
            };
            let spring = |x: &[Vec3]| {
                (1..7)
                    .map(|m| 0.5 * p.k * (norm(crate::geometry::sub(x[m], x[0])) - 1.0).powi(2))
                    .sum::<f64>()
            };
            let fb = fd_forces(&r, &[0], h, bend)[0].1;
            let fs = fd_forces(&r, &[0], h, spring)[0].1;
            println!("C {c} dz {dz} alpha {alpha}: bending z {:.6} (fd {:.6}), springs z {:.6} (fd {:.6})",
                q.bending_z, fb[2], q.interaction_z, fs[2]);
            assert!((q.bending_z - fb[2]).abs() <= 1e-6 * q.bending);
            assert!((q.interaction_z - fs[2]).abs() <= 1e-6 * q.interaction);
            assert!((norm(fb) - q.bending).abs() <= 1e-6 * q.bending);
            assert!((norm(fs) - q.interaction).abs() <= 1e-6 * q.interaction);
            // In the plane both forces balance by symmetry: the force is along z.
            assert!((q.bending - q.bending_z.abs()).abs() <= 1e-12 * q.bending);
            // The supplement's flipped area term adds to the angle term: its force is larger, same direction.
            assert!(q.bending_supplement > q.bending && q.bending_supplement_z * q.bending_z > 0.0);
        }
    }

    /// The height `dz*` in `(lo, hi)` where `net` changes sign from + (springs win, the centre rises) to -
    /// (bending wins, it flattens), by bisection; `None` if `net` does not go from + to - on the interval.
    fn zero_contour(c: f64, alpha: f64, rho: f64, lo: f64, hi: f64) -> Option<f64> {
        let net = |dz: f64| at(c, dz, alpha, rho).net;
        if !(net(lo) > 0.0 && net(hi) < 0.0) {
            return None;
        }
        let (mut a, mut b) = (lo, hi);
        for _ in 0..60 {
            let m = 0.5 * (a + b);
            if net(m) > 0.0 {
                a = m
            } else {
                b = m
            }
        }
        Some(0.5 * (a + b))
    }

    #[test]
    fn zero_contour_is_where_the_supplement_puts_it() {
        // Supplement, Fig. "model_config_bend_net": for alpha = 1.01 the element comes to a near flat
        // configuration; for alpha = 1.25 it comes to rest above flat; for alpha = 1.5, as it is compressed,
        // it always sits above flat at the height of the zero contour. Uncompressed, it flattens.
        // From dz = 1e-6 up: below about 1e-7 the angle defect K ~ dz^2 is lost in the rounding of
        // 2 pi - phi (its ulp is 9e-16), see the bending module.
        let dzs: Vec<f64> = (0..=60)
            .map(|k| 1e-6 * 10f64.powf(k as f64 / 10.0))
            .filter(|&d| d <= 0.3)
            .collect();
        for rho in RHOS {
            for c in [0.8, 0.9] {
                // alpha = 1.01: bending wins at every height down to 1e-6 (the contour is far below, ~(1-C)^50).
                for &dz in &dzs {
                    let q = at(c, dz, 1.01, rho);
                    assert!(
                        q.net < 0.0,
                        "alpha 1.01, rho {rho}, C {c}, dz {dz}: net {}",
                        q.net
                    );
                    assert!(
                        q.interaction_z > 0.0 && q.bending_z < 0.0,
                        "springs push up, bending pulls down"
                    );
                }
                // alpha = 1.25, 1.5: a zero contour above flat, higher for the larger alpha.
                let z125 =
                    zero_contour(c, 1.25, rho, 1e-6, 0.3).expect("alpha 1.25 has a sign change");
                let z15 =
                    zero_contour(c, 1.5, rho, 1e-6, 0.3).expect("alpha 1.5 has a sign change");
                println!("rho {rho}, C {c}: dz* = {z125:.4} (alpha 1.25), {z15:.4} (alpha 1.5)");
                assert!(1e-3 < z125 && z125 < z15, "dz*: {z125} vs {z15}");
                let q = at(c, z15, 1.5, rho);
                assert!(q.interaction_z > 0.0 && q.bending_z < 0.0);
            }
            // More compression, higher rest height.
            let z8 = zero_contour(0.8, 1.5, rho, 1e-6, 0.3).unwrap();
            let z9 = zero_contour(0.9, 1.5, rho, 1e-6, 0.3).unwrap();
            assert!(z8 > z9);
            // Uncompressed: bending wins at every small height, for every alpha; no contour.
            for alpha in ALPHAS {
                for &dz in &dzs {
                    assert!(
                        at(1.0, dz, alpha, rho).net < 0.0,
                        "C = 1, alpha {alpha}, dz {dz}"
                    );
                }
            }
        }
    }

    #[test]
    fn grid_is_row_major_and_checks_its_output() {
        let (cs, dzs) = ([0.8, 0.9, 1.0], [0.01, 0.1]);
        let p = CalibrationParams::default();
        let mut out = [CalibrationPoint::default(); 6];
        calibration_grid(&cs, &dzs, &p, &mut out).unwrap();
        assert_eq!(out[3], calibration_element(0.9, 0.1, &p).unwrap());
        assert!(calibration_grid(&cs, &dzs, &p, &mut out[..5]).is_err());
        assert!(calibration_element(0.0, 0.0, &p).is_err()); // degenerate element
        assert!(calibration_element(0.9, 0.1, &CalibrationParams { alpha: 0.5, ..p }).is_err());
    }

    /// Prints `net` (exact / supplement) over a grid, for each alpha and rho.
    #[test]
    #[ignore]
    fn print_grid() {
        let cs = [0.7, 0.8, 0.9, 0.95, 1.0];
        let dzs = [1e-4, 1e-3, 0.01, 0.05, 0.1, 0.2, 0.3, 0.5];
        for rho in RHOS {
            for alpha in ALPHAS {
                let mut out = vec![CalibrationPoint::default(); cs.len() * dzs.len()];
                calibration_grid(
                    &cs,
                    &dzs,
                    &CalibrationParams {
                        k: 20.0,
                        alpha,
                        rho,
                    },
                    &mut out,
                )
                .unwrap();
                println!("alpha {alpha} rho {rho}: dz = {dzs:?}");
                for (i, c) in cs.iter().enumerate() {
                    let row: Vec<String> = out[i * dzs.len()..(i + 1) * dzs.len()]
                        .iter()
                        .map(|q| format!("{:+.2e}/{:+.2e}", q.net, q.net_supplement))
                        .collect();
                    println!("  C {c:4}: {}", row.join(" "));
                }
            }
        }
    }
}
