//! Discrete Gaussian curvature of the epithelial surface `S^E` and the bending energy with its exact
//! gradient (MODEL.md, "Bending").
//!
//! ```text
//! phi_j = sum_{T in S^E, j in T} theta_j^T            angle sum at vertex j
//! A_j   = (1/3) sum_{T in S^E, j in T} area(T)        barycentric area of vertex j
//! K_j   = 2 pi - phi_j                                angle defect
//! G_j   = K_j / A_j                                   discrete Gaussian curvature
//! U_b   = sum_{j on S^E} beta psi(G_j)                psi(G) = |G|^alpha              (BendingLaw::Power)
//!                                                     psi(G) = (G^2 + delta^2)^(alpha/2)  (::Smoothed)
//! F_i   = -grad_i U_b = sum_j beta psi'(G_j) [ grad_i phi_j / A_j + (G_j / A_j) grad_i A_j ]
//! ```
//! using `grad G_j = -(A_j grad phi_j + K_j grad A_j) / A_j^2` and, for the power law,
//! `psi'(G) = alpha sgn(G) |G|^(alpha-1)` with `sgn(0) = 0` (for `alpha > 1` that is the exact derivative
//! at 0; for `alpha = 1` it is the zero subgradient).
//!
//! Per triangle `(a, b, c)`, angle at `a`, `u = b - a`, `v = c - a`, `n = u x v / |u x v|`,
//! `theta = atan2(|u x v|, u . v)`:
//! ```text
//! grad_b theta = -(n x u)/|u|^2,  grad_c theta = (n x v)/|v|^2,  grad_a theta = -grad_b theta - grad_c theta
//! grad_a area = (1/2) n x (c - b),  grad_b area = (1/2) n x (a - c),  grad_c area = (1/2) n x (b - a)
//! ```
//! With the edge vectors `d0 = p1 - p0, d1 = p2 - p1, d2 = p0 - p2` and `t_e = (n x d_e)/|d_e|^2`, the three
//! angles' gradients are `grad theta_0 = (t0 + t2, -t0, -t2)`, `grad theta_1 = (-t0, t0 + t1, -t1)`,
//! `grad theta_2 = (-t2, -t1, t1 + t2)` on `(p0, p1, p2)`, so that a weighted sum
//! `sum_k w_k grad theta_k` is `((w0-w1) t0 + (w0-w2) t2, (w1-w0) t0 + (w1-w2) t1, (w2-w0) t2 + (w2-w1) t1)`:
//! that is what [`add_curvature_gradients`] assembles.
//!
//! The computation is two passes over the triangles: the first accumulates `phi_j` and `A_j`; then per
//! node the coefficients `a_j = beta psi'(G_j) / A_j` and `b_j = a_j G_j`; the second pass adds
//! `a_j grad phi_j + b_j grad A_j` for the three vertices `j` of each triangle to its three corners.
//! Orientation of the triangles does not matter (angles and areas are unsigned).
//!
//! **Two angles per triangle** are computed, the third as `theta_2 = pi - theta_0 - theta_1` (the angles
//! of a plane triangle sum to `pi`). Its absolute error is a few `1e-16` (the rounding of `pi` and of the
//! two angles), the same order as that of an angle of its own, and it enters only the sums `phi_j`, which
//! carry that absolute error anyway (see the rounding floor below). The two are not the library `atan2`
//! (about 24 ns each, the most expensive part of the bending force) but [`angle`]: one division and a
//! polynomial, within `4.4e-16` of the exact angle (2.3 ulp at worst; the library's is 0.5 ulp), so that
//! `phi_j` moves in its last bits only; the angles of a chunk of triangles are evaluated side by side.
//!
//! **Degenerate triangles** (`|u x v| = 0`, or a non-finite corner) have no normal and no angle gradient:
//! every function here returns [`ForceError::DegenerateTriangle`] for them, found in the first pass before
//! any force is written. Skipping them would silently change the surface (and `G` of their vertices), so
//! the engine is left to report it. Thin but non-degenerate triangles (an angle under one degree) are
//! handled exactly.
//!
//! **Rounding floor.** `K_j = 2 pi - phi_j` is a difference of numbers near `2 pi`, so it carries an absolute
//! error of a few `1e-16`: a vertex raised by `dz` above a flat unit fan has `K ~ dz^2`, which is resolved
//! only for `dz` above about `1e-7`. Below that `G_j` is rounding noise of either sign (or exactly 0), and
//! with the power law at `alpha` near 1 the force `alpha beta sgn(G)|G|^(alpha-1) grad G` keeps a magnitude
//! of order `beta |grad G|`, with that noise's sign: on a flat sheet `grad G` vanishes with it, so the force
//! stays at rounding level (below 1e-14 on the flat lattice), but nothing finer than that is meaningful.

use super::{check_len, ForceError};
use crate::geometry::{cross, dot, sub, PeriodicBox, PeriodicTriangle, Vec3};
use std::f64::consts::PI;

/// The bending potential `psi(G)` per vertex.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum BendingLaw {
    /// `psi(G) = |G|^alpha`: the paper's model (default). Its force is discontinuous at flat vertices for
    /// `alpha` near 1.
    #[default]
    Power,
    /// `psi(G) = (G^2 + delta^2)^(alpha/2)`: a smoothed variant, differentiable at `G = 0`, an option that
    /// must be named in a scene. It differs from `|G|^alpha` by at most `delta^alpha` per vertex (its value
    /// on a flat vertex).
    Smoothed { delta: f64 },
}

/// Which force the bending term exerts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BendingForm {
    /// `F_i = -grad_i U_b`, exactly (MODEL.md; the default):
    /// `F_i = sum_j beta psi'(G_j) [grad_i phi_j / A_j + (G_j / A_j) grad_i A_j]`.
    #[default]
    Exact,
    /// The formula printed in the paper's supplement (its "Equations of motion"), with its area term's
    /// sign: `F_i = sum_j beta psi'(G_j) [grad_i phi_j / A_j - (G_j / A_j) grad_i A_j]`. MODEL.md: the
    /// supplement and the published code get the gradient wrong; this is that wrong force (the angle term
    /// exact, the area term flipped), offered only to compare with the published runs. It is not the
    /// gradient of `U_b` (the energy reported stays `U_b`), and it is not the published code's force either
    /// (which also divided the area gradient by a running partial sum of areas: not reconstructible from
    /// the paper). An option that must be named (`bending_supplement = 1`).
    Supplement,
}

/// Bending parameters: `U_b = sum_j beta psi(G_j)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BendingParams {
    /// Magnitude `beta = rho k` (CD^2 rad^-alpha). Default 4.
    pub beta: f64,
    /// Exponent `alpha`. Default 1.01.
    pub alpha: f64,
    /// The potential, default [`BendingLaw::Power`].
    pub law: BendingLaw,
    /// The force, default [`BendingForm::Exact`] (`-grad U_b`).
    pub form: BendingForm,
}

impl Default for BendingParams {
    fn default() -> Self {
        BendingParams {
            beta: 4.0,
            alpha: 1.01,
            law: BendingLaw::Power,
            form: BendingForm::Exact,
        }
    }
}

impl BendingParams {
    /// Checks the domain: `beta` finite; for the power law `alpha >= 1` (below 1 the force
    /// `|G|^(alpha-1)` is unbounded as a vertex flattens); for the smoothed law `alpha > 0` and `delta > 0`.
    pub fn validate(&self) -> Result<(), ForceError> {
        if !self.beta.is_finite() {
            return Err(ForceError::InvalidParameter { name: "beta" });
        }
        match self.law {
            BendingLaw::Power => {
                if !(self.alpha >= 1.0 && self.alpha.is_finite()) {
                    return Err(ForceError::InvalidParameter { name: "alpha" });
                }
            }
            BendingLaw::Smoothed { delta } => {
                if !(self.alpha > 0.0 && self.alpha.is_finite()) {
                    return Err(ForceError::InvalidParameter { name: "alpha" });
                }
                if !(delta > 0.0 && delta.is_finite()) {
                    return Err(ForceError::InvalidParameter { name: "delta" });
                }
            }
        }
        Ok(())
    }

    /// `beta psi(G)`: the bending energy of one vertex.
    #[inline]
    pub fn energy(&self, g: f64) -> f64 {
        match self.law {
            BendingLaw::Power => self.beta * g.abs().powf(self.alpha),
            BendingLaw::Smoothed { delta } => {
                self.beta * (g * g + delta * delta).powf(0.5 * self.alpha)
            }
        }
    }

    /// `(beta psi(G), beta psi'(G))` with one `powf`: `|G|^alpha = |G| |G|^(alpha-1)`,
    /// `(G^2 + delta^2)^(alpha/2) = (G^2 + delta^2) (G^2 + delta^2)^(alpha/2 - 1)`.
    #[inline]
    pub fn energy_and_derivative(&self, g: f64) -> (f64, f64) {
        match self.law {
            BendingLaw::Power => {
                let p = g.abs().powf(self.alpha - 1.0); // 0^0 = 1 for alpha = 1, and |G| = 0 then
                let d = if g == 0.0 {
                    0.0
                } else {
                    self.alpha * self.beta * g.signum() * p
                };
                (self.beta * g.abs() * p, d)
            }
            BendingLaw::Smoothed { delta } => {
                let s = g * g + delta * delta;
                let q = s.powf(0.5 * self.alpha - 1.0);
                (self.beta * s * q, self.alpha * self.beta * g * q)
            }
        }
    }

    /// `beta psi'(G)`: `alpha beta sgn(G) |G|^(alpha-1)` with `sgn(0) = 0`, or
    /// `alpha beta G (G^2 + delta^2)^(alpha/2 - 1)`.
    #[inline]
    pub fn energy_derivative(&self, g: f64) -> f64 {
        match self.law {
            BendingLaw::Power => {
                if g == 0.0 {
                    0.0
                } else {
                    self.alpha * self.beta * g.signum() * g.abs().powf(self.alpha - 1.0)
                }
            }
            BendingLaw::Smoothed { delta } => {
                self.alpha * self.beta * g * (g * g + delta * delta).powf(0.5 * self.alpha - 1.0)
            }
        }
    }
}

/// `tan(pi/8)` (rounded): the half-width of the sectors of [`angle`].
const TAN_PI_8: f64 = 0.41421356237309503;
/// `pi/4 = PI_4_HI + PI_4_LO`; `PI_4_HI` ends in three zero bits, so `k PI_4_HI` is exact for `k <= 4`.
const PI_4_HI: f64 = std::f64::consts::FRAC_PI_4;
const PI_4_LO: f64 = 3.061616997868383e-17;
/// `atan(t) = t + t^3 Q(t^2)` for `|t| <= 0.415`: `Q` interpolates `(atan(t) - t)/t^3` at 12 Chebyshev
/// nodes in `t^2` (computed with mpmath at 60 digits). Relative error of `t + t^3 Q(t^2)` with these
/// rounded coefficients, in exact arithmetic: below `3e-18` (measured on a grid of 4000 points).
const ATAN_Q: [f64; 12] = [
    -0.3333333333333333,
    0.19999999999999796,
    -0.14285714285657905,
    0.11111111104968344,
    -0.09090908744208105,
    0.0769229610686024,
    -0.06666420078310456,
    0.058788738273250145,
    -0.0523004870785545,
    0.0454974674693753,
    -0.03452316453178535,
    0.016233329227285986,
];

/// The angle `atan2(y, x)` in `(0, pi)` for `y > 0` (a triangle's `|u x v|` and `u . v`), without the
/// library `atan2` (the most expensive part of the bending force).
///
/// The plane is cut in five sectors of half-width `pi/8` around `k pi/4`, `k = 0..4`; in each, one
/// division gives `t = tan(theta - k pi/4)` with `|t| <= tan(pi/8) (1 + 4 eps) < 0.415`:
/// `y/x` (`k = 0, 4`), `-x/y` (`k = 2`), `(y - x)/(y + x)` (`k = 1`), `(x + y)/(x - y)` (`k = 3`). Then
/// `theta = k PI_4_HI + (atan(t) + k PI_4_LO)` with the polynomial of [`ATAN_Q`].
///
/// **Error bound** against the exact `atan2(y, x)` of the given doubles (`u = 2^-53`): the rounding of
/// `t` (at most `3u` relative) moves the angle by at most `|t| 3u/(1 + t^2) < 1.25u`; the polynomial adds
/// below `3e-18` relative; its evaluation (`|t^3 Q| < 0.024`) about `0.12u`; the two final additions
/// `0.25u + ulp(theta)/2`. In all at most `1.9u + ulp(theta)/2 < 4.4e-16` absolute, below `6e-16`
/// relative for `theta >= pi/8` and `2.6u` relative below. Measured against mpmath on 2e5 angles
/// (uniform, and within 1e-9 of the sector boundaries): at most 2.4e-16 absolute, 2.3 ulp (the library
/// `atan2`: 0.51 ulp). The test `fast_angle_against_the_library_atan2` checks the bound against `atan2`.
/// Exact where the library is on the angles of integer triangles: `pi/4` for `x = y`, `pi/2` for `x = 0`.
#[inline(always)]
fn angle(y: f64, x: f64) -> f64 {
    // Selects, not branches: the angles of a chunk are evaluated side by side (see
    // `angle_sums_and_areas`), and the sector of each is data.
    let a = x.abs();
    let (c1, c2, c3) = (y <= TAN_PI_8 * a, a <= TAN_PI_8 * y, x > 0.0);
    let num = if c1 {
        y
    } else if c2 {
        -x
    } else if c3 {
        y - x
    } else {
        x + y
    };
    let den = if c1 {
        x
    } else if c2 {
        y
    } else if c3 {
        y + x
    } else {
        x - y
    };
    let k = if c1 {
        if x < 0.0 {
            4.0
        } else {
            0.0
        }
    } else if c2 {
        2.0
    } else if c3 {
        1.0
    } else {
        3.0
    };
    let t = num / den;
    // Q(s) by Estrin's scheme (a dependency chain of 4 multiply-adds instead of 11).
    let s = t * t;
    let (s2, c) = (s * s, &ATAN_Q);
    let s4 = s2 * s2;
    let s8 = s4 * s4;
    let e = [
        c[0] + c[1] * s,
        c[2] + c[3] * s,
        c[4] + c[5] * s,
        c[6] + c[7] * s,
        c[8] + c[9] * s,
        c[10] + c[11] * s,
    ];
    let f = [e[0] + e[1] * s2, e[2] + e[3] * s2, e[4] + e[5] * s2];
    let q = (f[0] + f[1] * s4) + f[2] * s8;
    k * PI_4_HI + ((t + t * (s * q)) + k * PI_4_LO)
}

/// The three corners of triangle `t`, as images in one frame.
#[inline]
fn corners(r: &[Vec3], bx: &PeriodicBox, t: &PeriodicTriangle) -> [Vec3; 3] {
    [
        bx.image(r[t.v[0] as usize], t.shift[0]),
        bx.image(r[t.v[1] as usize], t.shift[1]),
        bx.image(r[t.v[2] as usize], t.shift[2]),
    ]
}

/// `|(p1 - p0) x (p2 - p0)|^2` of triangle `t` (number `ti`), as the angle pass computes it, or
/// [`ForceError::DegenerateTriangle`] when it is not positive and finite.
#[inline]
fn twice_area_squared(
    r: &[Vec3],
    bx: &PeriodicBox,
    t: &PeriodicTriangle,
    ti: usize,
) -> Result<f64, ForceError> {
    let [p0, p1, p2] = corners(r, bx, t);
    let c = cross(sub(p1, p0), sub(p2, p0));
    let c2 = dot(c, c);
    if !(c2 > 0.0 && c2.is_finite()) {
        return Err(ForceError::DegenerateTriangle { triangle: ti });
    }
    Ok(c2)
}

/// Checks the triangles' node indices.
fn check_triangles(n: usize, tris: &[PeriodicTriangle]) -> Result<(), ForceError> {
    for (item, t) in tris.iter().enumerate() {
        for &v in &t.v {
            if v as usize >= n {
                return Err(ForceError::NodeOutOfRange {
                    item,
                    node: v as usize,
                });
            }
        }
    }
    Ok(())
}

/// First pass: overwrites `phi[j]` with the angle sum `phi_j` and `area[j]` with `A_j = (1/3) sum area(T)`
/// over the triangles at `j`; both are 0 for nodes on no triangle. Errors: lengths and indices (before
/// anything is written), [`ForceError::DegenerateTriangle`] (`phi` and `area` then hold partial sums).
pub fn angle_sums_and_areas(
    r: &[Vec3],
    bx: &PeriodicBox,
    tris: &[PeriodicTriangle],
    phi: &mut [f64],
    area: &mut [f64],
) -> Result<(), ForceError> {
    let n = r.len();
    check_len("phi", phi.len(), n)?;
    check_len("area", area.len(), n)?;
    check_triangles(n, tris)?;
    phi.fill(0.0);
    area.fill(0.0);
    // Per chunk of triangles: the geometry, then the angles side by side (their divisions and
    // polynomials are independent), then the sums in the triangles' order.
    const CHUNK: usize = 16;
    let (mut y, mut x) = ([1.0; CHUNK], [[1.0; 2]; CHUNK]);
    let mut theta = [[0.0; 2]; CHUNK];
    for (c0, chunk) in tris.chunks(CHUNK).enumerate() {
        for (q, t) in chunk.iter().enumerate() {
            let [p0, p1, p2] = corners(r, bx, t);
            let d0 = sub(p1, p0);
            let d1 = sub(p2, p1);
            let d2 = sub(p0, p2);
            let c = cross(d0, sub(p2, p0));
            let c2 = dot(c, c);
            if !(c2 > 0.0 && c2.is_finite()) {
                return Err(ForceError::DegenerateTriangle {
                    triangle: c0 * CHUNK + q,
                });
            }
            // theta_k = atan2(|u x v|, u . v) with u, v the two edges leaving corner k.
            y[q] = c2.sqrt();
            x[q] = [-dot(d0, d2), -dot(d1, d0)];
        }
        for q in 0..CHUNK {
            theta[q] = [angle(y[q], x[q][0]), angle(y[q], x[q][1])];
        }
        for (q, t) in chunk.iter().enumerate() {
            // The third angle from the angle sum pi (see the module doc for its accuracy).
            let [theta0, theta1] = theta[q];
            let th = [theta0, theta1, PI - theta0 - theta1];
            let third = y[q] / 6.0;
            for (&v, th) in t.v.iter().zip(th) {
                phi[v as usize] += th;
                area[v as usize] += third;
            }
        }
    }
    Ok(())
}

/// The vertex areas alone: overwrites `area[j]` with `A_j = (1/3) sum area(T)` over the triangles at `j`
/// (0 for nodes on no triangle), the same bits as [`angle_sums_and_areas`] leaves there, without the
/// angles (the density-dependent death reads only `A_j`). Errors as [`angle_sums_and_areas`].
pub fn vertex_areas(
    r: &[Vec3],
    bx: &PeriodicBox,
    tris: &[PeriodicTriangle],
    area: &mut [f64],
) -> Result<(), ForceError> {
    check_len("area", area.len(), r.len())?;
    check_triangles(r.len(), tris)?;
    area.fill(0.0);
    for (ti, t) in tris.iter().enumerate() {
        let third = twice_area_squared(r, bx, t, ti)?.sqrt() / 6.0;
        for &v in &t.v {
            area[v as usize] += third;
        }
    }
    Ok(())
}

/// The discrete Gaussian curvature: overwrites `g[j]` with `G_j = (2 pi - phi_j) / A_j` and `area[j]` with
/// `A_j` for every vertex of the triangles, and both with 0 for nodes on no triangle. Errors as
/// [`angle_sums_and_areas`].
pub fn curvature(
    r: &[Vec3],
    bx: &PeriodicBox,
    tris: &[PeriodicTriangle],
    g: &mut [f64],
    area: &mut [f64],
) -> Result<(), ForceError> {
    angle_sums_and_areas(r, bx, tris, g, area)?;
    for (gj, &aj) in g.iter_mut().zip(area.iter()) {
        // A node is on the surface iff it has a (non-degenerate, hence positive-area) triangle.
        *gj = if aj > 0.0 { (2.0 * PI - *gj) / aj } else { 0.0 };
    }
    Ok(())
}

/// The bending energy `U_b = sum_{j on S^E} beta psi(G_j)`; fills `g` and `area` as [`curvature`] does.
pub fn bending_energy(
    r: &[Vec3],
    bx: &PeriodicBox,
    tris: &[PeriodicTriangle],
    params: &BendingParams,
    g: &mut [f64],
    area: &mut [f64],
) -> Result<f64, ForceError> {
    bending_energy_masked(r, bx, tris, params, None, g, area)
}

/// [`bending_energy`] without the vertices `skip` marks (one entry per node; `None`: none skipped), as
/// [`open_star_vertices`] marks the rims of holes for the option `bending_closed_stars`.
pub fn bending_energy_masked(
    r: &[Vec3],
    bx: &PeriodicBox,
    tris: &[PeriodicTriangle],
    params: &BendingParams,
    skip: Option<&[bool]>,
    g: &mut [f64],
    area: &mut [f64],
) -> Result<f64, ForceError> {
    params.validate()?;
    if let Some(s) = skip {
        check_len("skip", s.len(), r.len())?;
    }
    curvature(r, bx, tris, g, area)?;
    let skipped = |j: usize| skip.is_some_and(|s| s[j]);
    Ok(g.iter()
        .zip(area.iter())
        .enumerate()
        .filter(|&(j, (_, &a))| a > 0.0 && !skipped(j))
        .map(|(_, (&gj, _))| params.energy(gj))
        .sum())
}

/// Marks in `open` (resized to `n`, one entry per node) the vertices whose star in the surface `tris` is
/// not closed: the ends of every edge that is not in exactly two triangles (an edge is its two nodes
/// and their relative image shift, so that an edge across the periodic boundary is one edge). On a
/// closed surface nothing is marked; a triangle missing from one marks its three corners. `keys` is
/// scratch. Errors: an index out of range (nothing marked).
pub fn open_star_vertices(
    n: usize,
    tris: &[PeriodicTriangle],
    keys: &mut Vec<(u32, u32, [i32; 2])>,
    open: &mut Vec<bool>,
) -> Result<(), ForceError> {
    check_triangles(n, tris)?;
    keys.clear();
    for t in tris {
        for k in 0..3 {
            let (a, b) = (
                (t.v[k], t.shift[k]),
                (t.v[(k + 1) % 3], t.shift[(k + 1) % 3]),
            );
            let (a, b) = if (a.0, a.1) <= (b.0, b.1) {
                (a, b)
            } else {
                (b, a)
            };
            keys.push((a.0, b.0, [b.1[0] - a.1[0], b.1[1] - a.1[1]]));
        }
    }
    keys.sort_unstable();
    open.clear();
    open.resize(n, false);
    for run in keys.chunk_by(|x, y| x == y) {
        if run.len() != 2 {
            open[run[0].0 as usize] = true;
            open[run[0].1 as usize] = true;
        }
    }
    Ok(())
}

/// Adds `-grad U_b` into `forces` (with [`BendingForm::Supplement`], the supplement's force instead:
/// `b_j = -a_j G_j` below) and returns `U_b`. Also leaves `G_j` in `g` and `A_j` in `area` (as
/// [`curvature`]) and the coefficients `[a_j, b_j]` of the module doc in the scratch `coef`; all slices
/// have one entry per node.
///
/// Errors: parameters, lengths, indices, [`ForceError::DegenerateTriangle`] and
/// [`ForceError::NonFiniteCurvature`] are found before `forces` is touched;
/// [`ForceError::NonFiniteForce`] (overflow, only with edges shorter than about 1e-150) leaves `forces`
/// partly updated. No allocation.
#[allow(clippy::too_many_arguments)]
pub fn bending_forces(
    r: &[Vec3],
    bx: &PeriodicBox,
    tris: &[PeriodicTriangle],
    params: &BendingParams,
    g: &mut [f64],
    area: &mut [f64],
    coef: &mut [[f64; 2]],
    forces: &mut [Vec3],
) -> Result<f64, ForceError> {
    bending_forces_masked(r, bx, tris, params, None, g, area, coef, forces)
}

/// [`bending_forces`] of the potential without the vertices `skip` marks (see
/// [`bending_energy_masked`]): their `a_j = b_j = 0`, so the force is the exact gradient of
/// `sum_{j not skipped} beta psi(G_j)` (the skipped vertices still move under their neighbours' terms).
#[allow(clippy::too_many_arguments)]
pub fn bending_forces_masked(
    r: &[Vec3],
    bx: &PeriodicBox,
    tris: &[PeriodicTriangle],
    params: &BendingParams,
    skip: Option<&[bool]>,
    g: &mut [f64],
    area: &mut [f64],
    coef: &mut [[f64; 2]],
    forces: &mut [Vec3],
) -> Result<f64, ForceError> {
    params.validate()?;
    let n = r.len();
    check_len("coef", coef.len(), n)?;
    check_len("forces", forces.len(), n)?;
    if let Some(s) = skip {
        check_len("skip", s.len(), n)?;
    }
    curvature(r, bx, tris, g, area)?;
    // Monomorphised for each case: without a mask the loop has no test per vertex.
    let energy = match skip {
        None => vertex_weights(params, g, area, coef, |_| false)?,
        Some(s) => vertex_weights(params, g, area, coef, |j| s[j])?,
    };
    assemble(r, bx, tris, coef, forces)?;
    Ok(energy)
}

/// The weights `coef[j] = [a_j, b_j]` of the bending force (see [`bending_forces`]) of every vertex on the
/// surface (`A_j > 0`) but the `skipped`, `[0, 0]` elsewhere, and the energy of those vertices.
fn vertex_weights(
    params: &BendingParams,
    g: &[f64],
    area: &[f64],
    coef: &mut [[f64; 2]],
    skipped: impl Fn(usize) -> bool,
) -> Result<f64, ForceError> {
    let mut energy = 0.0;
    for (j, c) in coef.iter_mut().enumerate() {
        let aj = area[j];
        if aj > 0.0 && !skipped(j) {
            let gj = g[j];
            let (u, du) = params.energy_and_derivative(gj);
            let a = du / aj;
            let b = match params.form {
                BendingForm::Exact => a * gj,
                BendingForm::Supplement => -(a * gj),
            };
            if !(a.is_finite() && b.is_finite() && u.is_finite()) {
                return Err(ForceError::NonFiniteCurvature { node: j });
            }
            *c = [a, b];
            energy += u;
        } else {
            *c = [0.0, 0.0];
        }
    }
    Ok(energy)
}

/// Adds `sum_j (coef[j][0] grad_i phi_j + coef[j][1] grad_i A_j)` to `out[i]` for every node `i`: the
/// gradient of `sum_j a_j phi_j + b_j A_j` with the weights held fixed. With `a_j = beta psi'(G_j) / A_j`,
/// `b_j = a_j G_j` it is the bending force; with `a_j = -1, b_j = 0` it is `sum_j grad K_j`. Triangles are
/// validated first (errors as [`angle_sums_and_areas`], then [`ForceError::NonFiniteForce`]).
pub fn add_curvature_gradients(
    r: &[Vec3],
    bx: &PeriodicBox,
    tris: &[PeriodicTriangle],
    coef: &[[f64; 2]],
    out: &mut [Vec3],
) -> Result<(), ForceError> {
    let n = r.len();
    check_len("coef", coef.len(), n)?;
    check_len("out", out.len(), n)?;
    check_triangles(n, tris)?;
    for (ti, t) in tris.iter().enumerate() {
        twice_area_squared(r, bx, t, ti)?;
    }
    assemble(r, bx, tris, coef, out)
}

/// Second pass (triangles already validated): adds `a_j grad phi_j + b_j grad A_j` per triangle.
fn assemble(
    r: &[Vec3],
    bx: &PeriodicBox,
    tris: &[PeriodicTriangle],
    coef: &[[f64; 2]],
    out: &mut [Vec3],
) -> Result<(), ForceError> {
    for (ti, t) in tris.iter().enumerate() {
        let [p0, p1, p2] = corners(r, bx, t);
        let d0 = sub(p1, p0);
        let d1 = sub(p2, p1);
        let d2 = sub(p0, p2);
        let c = cross(d0, sub(p2, p0));
        let inv_twice_area = 1.0 / dot(c, c).sqrt();
        let nrm = [
            c[0] * inv_twice_area,
            c[1] * inv_twice_area,
            c[2] * inv_twice_area,
        ];
        let nd0 = cross(nrm, d0);
        let nd1 = cross(nrm, d1);
        let nd2 = cross(nrm, d2);
        // t_e = (n x d_e) / |d_e|^2 and grad area = (1/2) n x d_(opposite edge).
        let s0 = 1.0 / dot(d0, d0);
        let s1 = 1.0 / dot(d1, d1);
        let s2 = 1.0 / dot(d2, d2);
        let [c0, c1, c2] = [
            coef[t.v[0] as usize],
            coef[t.v[1] as usize],
            coef[t.v[2] as usize],
        ];
        let (w0, w1, w2) = (c0[0], c1[0], c2[0]);
        // sum_k b_k grad A_k = sum_k b_k (1/3) grad area; times the 1/2 of grad area.
        let half_b = (c0[1] + c1[1] + c2[1]) / 6.0;
        // Corner 0: (w0-w1) t0 + (w0-w2) t2 + (b/3) (1/2) n x d1, and cyclically.
        let k00 = (w0 - w1) * s0;
        let k02 = (w0 - w2) * s2;
        let k10 = (w1 - w0) * s0;
        let k11 = (w1 - w2) * s1;
        let k22 = (w2 - w0) * s2;
        let k21 = (w2 - w1) * s1;
        let mut f = [[0.0; 3]; 3];
        for d in 0..3 {
            f[0][d] = k00 * nd0[d] + k02 * nd2[d] + half_b * nd1[d];
            f[1][d] = k10 * nd0[d] + k11 * nd1[d] + half_b * nd2[d];
            f[2][d] = k22 * nd2[d] + k21 * nd1[d] + half_b * nd0[d];
        }
        let total: f64 = f.iter().flatten().map(|x| x.abs()).sum();
        if !total.is_finite() {
            return Err(ForceError::NonFiniteForce { triangle: ti });
        }
        for k in 0..3 {
            let o = &mut out[t.v[k] as usize];
            o[0] += f[k][0];
            o[1] += f[k][1];
            o[2] += f[k][2];
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::forces::test_support::{
        fd_forces, max_abs, perturb, rel_error, square_sheet, translate, triangular_sheet, System,
    };
    use crate::geometry::norm;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Central-difference step (coordinates O(1-10), energies O(100)): truncation ~h^2, rounding ~1e-16 U/h,
    /// both far below the 1e-6 tolerance.
    const H: f64 = 1e-6;

    fn forces(s: &System, p: &BendingParams) -> (Vec<Vec3>, f64, Vec<f64>, Vec<f64>) {
        let n = s.r.len();
        let (mut g, mut a, mut c) = (vec![0.0; n], vec![0.0; n], vec![[0.0; 2]; n]);
        let mut f = vec![[0.0; 3]; n];
        let u = bending_forces(&s.r, &s.bx, &s.tris, p, &mut g, &mut a, &mut c, &mut f).unwrap();
        (f, u, g, a)
    }

    fn energy_fn<'a>(s: &'a System, p: &'a BendingParams) -> impl FnMut(&[Vec3]) -> f64 + 'a {
        let n = s.r.len();
        let (mut g, mut a) = (vec![0.0; n], vec![0.0; n]);
        move |x: &[Vec3]| bending_energy(x, &s.bx, &s.tris, p, &mut g, &mut a).unwrap()
    }

    /// FD check of the bending force on every node; returns the relative error.
    fn fd_check(s: &System, p: &BendingParams) -> f64 {
        let (f, u, _, _) = forces(s, p);
        let mut e = energy_fn(s, p);
        assert!((e(&s.r) - u).abs() <= 1e-12 * u.abs().max(1.0));
        let all: Vec<usize> = (0..s.r.len()).collect();
        let fd = fd_forces(&s.r, &all, H, e);
        rel_error(&fd, &f)
    }

    fn perturbed_sheet(seed: u64) -> System {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut s = triangular_sheet(8, 10);
        perturb(&mut s, &mut rng, 0.25);
        s
    }

    fn min_abs_g(s: &System) -> f64 {
        let (_, _, g, _) = forces(s, &BendingParams::default());
        g.iter().fold(f64::INFINITY, |m, x| m.min(x.abs()))
    }

    fn straddles(s: &System) -> bool {
        s.tris
            .iter()
            .any(|t| t.shift.iter().any(|&sh| sh != [0, 0]))
    }

    /// The supplement's force (`BendingForm::Supplement`) is the gradient of `sum_j a_j phi_j - b_j A_j`
    /// with the exact weights `a_j = beta psi'(G_j) / A_j`, `b_j = a_j G_j` held at their values: checked
    /// by central differences of that sum through the angle pass alone (not the gradient code). It
    /// differs from the exact force (the area term enters with the other sign) and reports the same
    /// `U_b`, `G_j` and `A_j`.
    #[test]
    fn supplement_force_is_the_exact_angle_term_and_the_flipped_area_term() {
        for seed in 0..5 {
            let s = perturbed_sheet(seed);
            let n = s.r.len();
            let exact = BendingParams::default();
            let supp = BendingParams {
                form: BendingForm::Supplement,
                ..exact
            };
            let (fe, ue, g, a) = forces(&s, &exact);
            let (fs, us, gs, as_) = forces(&s, &supp);
            assert_eq!(ue.to_bits(), us.to_bits());
            assert!(g.iter().zip(&gs).all(|(x, y)| x.to_bits() == y.to_bits()));
            assert!(a.iter().zip(&as_).all(|(x, y)| x.to_bits() == y.to_bits()));
            let w: Vec<[f64; 2]> = (0..n)
                .map(|j| {
                    if a[j] > 0.0 {
                        let aj = exact.energy_derivative(g[j]) / a[j];
                        [aj, aj * g[j]]
                    } else {
                        [0.0, 0.0]
                    }
                })
                .collect();
            let (mut phi, mut ar) = (vec![0.0; n], vec![0.0; n]);
            // fd_forces returns minus the gradient: differentiate minus the weighted sum.
            let minus_weighted = |x: &[Vec3]| {
                angle_sums_and_areas(x, &s.bx, &s.tris, &mut phi, &mut ar).unwrap();
                -(0..n)
                    .map(|j| w[j][0] * phi[j] - w[j][1] * ar[j])
                    .sum::<f64>()
            };
            let all: Vec<usize> = (0..n).collect();
            let fd = fd_forces(&s.r, &all, H, minus_weighted);
            let err = rel_error(&fd, &fs);
            println!("seed {seed}: supplement force against its frozen-weight gradient {err:.2e}");
            assert!(err <= 1e-6, "seed {seed}: relative error {err}");
            let scale = max_abs(&fe);
            let diff = fe
                .iter()
                .zip(&fs)
                .flat_map(|(x, y)| (0..3).map(move |d| (x[d] - y[d]).abs()))
                .fold(0.0f64, f64::max);
            assert!(
                diff > 1e-3 * scale,
                "seed {seed}: the two forces differ by {diff} only"
            );
        }
    }

    /// `vertex_areas` leaves in `area` the bits `angle_sums_and_areas` leaves there, on perturbed
    /// periodic sheets (every node on triangles) and with nodes on no triangle; refuses what it refuses.
    #[test]
    fn vertex_areas_are_the_areas_of_the_angle_pass() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for k in 0..20 {
            let mut s = triangular_sheet(6 + k % 3, 6);
            perturb(&mut s, &mut rng, 0.3);
            // Drop some triangles so that some nodes are on none.
            if k % 2 == 1 {
                s.tris.truncate(s.tris.len() / 3);
            }
            let n = s.r.len();
            let (mut phi, mut want) = (vec![0.0; n], vec![0.0; n]);
            angle_sums_and_areas(&s.r, &s.bx, &s.tris, &mut phi, &mut want).unwrap();
            let mut got = vec![f64::NAN; n];
            vertex_areas(&s.r, &s.bx, &s.tris, &mut got).unwrap();
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want), "sheet {k}");
            assert_eq!(got.contains(&0.0), k % 2 == 1);
        }
        let mut s = triangular_sheet(6, 6);
        let mut area = vec![0.0; s.r.len()];
        assert!(matches!(
            vertex_areas(&s.r, &s.bx, &s.tris, &mut area[1..]),
            Err(ForceError::LengthMismatch { .. })
        ));
        let t = s.tris[4];
        s.r[t.v[1] as usize] = s.bx.image(
            s.r[t.v[0] as usize],
            [t.shift[0][0] - t.shift[1][0], t.shift[0][1] - t.shift[1][1]],
        );
        assert!(matches!(
            vertex_areas(&s.r, &s.bx, &s.tris, &mut area),
            Err(ForceError::DegenerateTriangle { .. })
        ));
        s.tris[0].v[2] = s.r.len() as u32;
        assert!(matches!(
            vertex_areas(&s.r, &s.bx, &s.tris, &mut area),
            Err(ForceError::NodeOutOfRange { .. })
        ));
    }

    /// The next double above `x > 0` minus `x`.
    fn ulp(x: f64) -> f64 {
        f64::from_bits(x.to_bits() + 1) - x
    }

    #[test]
    fn fast_angle_against_the_library_atan2() {
        // `angle` is within 4.4e-16 of the exact angle (its doc), the library within one ulp: so they
        // differ by at most 4.4e-16 + ulp. Angles uniform in (0, pi), lengths over ten orders of magnitude,
        // angles within 1e-9 of the sector boundaries (odd multiples of pi/8), tiny angles.
        let mut rng = ChaCha8Rng::seed_from_u64(41);
        let (mut worst_ulp, mut worst_rel) = (0.0f64, 0.0f64);
        for n in 0..400_000 {
            let th = match n % 4 {
                0 => {
                    (2 * rng.random_range(0..4) + 1) as f64 * PI / 8.0
                        + rng.random_range(-1e-9..1e-9)
                }
                1 => rng.random_range(-30.0f64..0.0).exp(),
                2 => PI - rng.random_range(-30.0f64..0.0).exp(),
                _ => rng.random_range(0.0..PI),
            };
            let len = rng.random_range(-11.5f64..11.5).exp();
            let (y, x) = (len * th.sin(), len * th.cos());
            #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN too
            if !(y > 0.0) {
                continue;
            }
            let (a, b) = (angle(y, x), y.atan2(x));
            let err = (a - b).abs();
            assert!(
                err <= 4.4e-16 + ulp(b),
                "angle({y:e}, {x:e}) = {a:e}, atan2 {b:e}"
            );
            worst_ulp = worst_ulp.max(err / ulp(b));
            worst_rel = worst_rel.max(err / b);
        }
        println!("angle against atan2: at most {worst_ulp:.2} ulp, {worst_rel:.2e} relative");
        assert!(worst_rel < 1e-15);
        // Exactly the library's value on the angles of integer triangles, and at the extremes.
        for (y, x) in [
            (1.0, 1.0),
            (1.0, 0.0),
            (1.0, -1.0),
            (2.0, 2.0),
            (3.0, -3.0),
            (1.0, 1e300),
        ] {
            assert_eq!(angle(y, x), f64::atan2(y, x), "({y}, {x})");
        }
        assert_eq!(angle(1.0, -1e300), PI);
        assert_eq!(angle(1.0, f64::INFINITY), 0.0);
        assert!(angle(1.0, f64::NAN).is_nan());
    }

    fn open_stars(s: &System) -> Vec<bool> {
        let (mut keys, mut open) = (Vec::new(), Vec::new());
        open_star_vertices(s.r.len(), &s.tris, &mut keys, &mut open).unwrap();
        open
    }

    /// A closed periodic sheet has no open star; a missing triangle opens exactly its three corners' stars,
    /// two missing neighbours exactly their four corners'; an index out of range is an error.
    #[test]
    fn open_stars_are_the_rims_of_holes() {
        let mut s = triangular_sheet(8, 10);
        assert!(open_stars(&s).iter().all(|&o| !o));
        let t0 = s.tris.remove(17);
        let marked = |o: &[bool]| -> Vec<usize> { (0..o.len()).filter(|&j| o[j]).collect() };
        let mut corners: Vec<usize> = t0.v.iter().map(|&v| v as usize).collect();
        corners.sort_unstable();
        assert_eq!(marked(&open_stars(&s)), corners);
        // A triangle sharing an edge with the hole (two of its corners).
        let k = s
            .tris
            .iter()
            .position(|t| t.v.iter().filter(|v| t0.v.contains(v)).count() == 2)
            .unwrap();
        let t1 = s.tris.remove(k);
        corners.extend(t1.v.iter().map(|&v| v as usize));
        corners.sort_unstable();
        corners.dedup();
        assert_eq!(corners.len(), 4);
        assert_eq!(marked(&open_stars(&s)), corners);
        let (mut keys, mut open) = (Vec::new(), Vec::new());
        assert!(open_star_vertices(3, &s.tris, &mut keys, &mut open).is_err());
    }

    /// The option `bending_closed_stars`: on a sheet with a hole, the masked force is the exact gradient of
    /// the potential without the rim's vertices (central differences), and it differs from the whole
    /// potential's force (the rim's `G_j` measure the hole); on the closed sheet nothing is masked and
    /// the force is the same to the bit.
    #[test]
    fn closed_star_bending_is_the_gradient_of_the_restricted_potential() {
        let p = BendingParams::default();
        let mut s = (0..)
            .map(|k| perturbed_sheet(7 + 100 * k))
            .find(|s| min_abs_g(s) > 1e-3)
            .unwrap();
        let n = s.r.len();
        let masked = |s: &System, skip: &[bool]| {
            let (mut g, mut a, mut c) = (vec![0.0; n], vec![0.0; n], vec![[0.0; 2]; n]);
            let mut f = vec![[0.0; 3]; n];
            let u = bending_forces_masked(
                &s.r,
                &s.bx,
                &s.tris,
                &p,
                Some(skip),
                &mut g,
                &mut a,
                &mut c,
                &mut f,
            )
            .unwrap();
            (f, u)
        };
        // Closed: no vertex skipped, the same bits as the unmasked force.
        let none = open_stars(&s);
        assert!(none.iter().all(|&o| !o));
        assert_eq!(masked(&s, &none), {
            let (f, u, _, _) = forces(&s, &p);
            (f, u)
        });
        // A hole.
        s.tris.remove(40);
        let skip = open_stars(&s);
        assert_eq!(skip.iter().filter(|&&o| o).count(), 3);
        let (f, u) = masked(&s, &skip);
        let (mut g, mut a) = (vec![0.0; n], vec![0.0; n]);
        let mut e = |x: &[Vec3]| {
            bending_energy_masked(x, &s.bx, &s.tris, &p, Some(&skip), &mut g, &mut a).unwrap()
        };
        assert!((e(&s.r) - u).abs() <= 1e-12 * u.abs().max(1.0));
        let all: Vec<usize> = (0..n).collect();
        let fd = fd_forces(&s.r, &all, H, &mut e);
        let err = rel_error(&fd, &f);
        assert!(err <= 1e-6, "relative error {err}");
        let (whole, _, gw, _) = forces(&s, &p);
        let rim_g = (0..n)
            .filter(|&j| skip[j])
            .map(|j| gw[j].abs())
            .fold(0.0, f64::max);
        let diff = whole
            .iter()
            .zip(&f)
            .map(|(a, b)| norm(sub(*a, *b)))
            .fold(0.0, f64::max);
        assert!(
            rim_g > 1.0 && diff > 0.1 * max_abs(&whole),
            "rim |G| {rim_g}, difference {diff}"
        );
        // A mask of the wrong length is refused.
        let (mut g, mut a, mut c) = (vec![0.0; n], vec![0.0; n], vec![[0.0; 2]; n]);
        let mut f = vec![[0.0; 3]; n];
        assert!(bending_forces_masked(
            &s.r,
            &s.bx,
            &s.tris,
            &p,
            Some(&skip[1..]),
            &mut g,
            &mut a,
            &mut c,
            &mut f
        )
        .is_err());
    }

    #[test]
    fn forces_match_finite_differences_for_each_alpha() {
        for (seed, alpha) in [(1, 1.01), (2, 1.25), (3, 1.5), (4, 2.0), (5, 1.0)] {
            // |G|^alpha is smooth only away from G = 0: take the first configuration (seed, seed + 100, ...)
            // that keeps every vertex clear of it.
            let s = (0..)
                .map(|k| perturbed_sheet(seed + 100 * k))
                .find(|s| min_abs_g(s) > 1e-3)
                .unwrap();
            assert!(straddles(&s));
            let p = BendingParams {
                alpha,
                ..Default::default()
            };
            let err = fd_check(&s, &p);
            println!("alpha {alpha}: rel error {err:.2e}");
            assert!(err <= 1e-6, "alpha {alpha}: relative error {err}");
        }
    }

    #[test]
    fn smoothed_law_matches_finite_differences_even_at_flat_vertices() {
        let p = BendingParams {
            law: BendingLaw::Smoothed { delta: 0.1 },
            ..Default::default()
        };
        let err = fd_check(&perturbed_sheet(6), &p);
        println!("smoothed, perturbed: rel error {err:.2e}");
        assert!(err <= 1e-6);
        // A spike on a flat sheet: most vertices have G = 0, where the smoothed law is differentiable.
        let mut s = triangular_sheet(8, 10);
        s.r[34][2] += 0.3;
        let err = fd_check(&s, &p);
        println!("smoothed, spike: rel error {err:.2e}");
        assert!(err <= 1e-6);
        // Its energy is beta delta^alpha per flat vertex.
        let flat = triangular_sheet(8, 10);
        let (_, u, _, _) = forces(&flat, &p);
        assert!((u - 80.0 * 4.0 * 0.1f64.powf(1.01)).abs() < 1e-9);
    }

    #[test]
    fn thin_triangle_under_one_degree() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let mut s = triangular_sheet(8, 10);
        // Move node P of triangle (P, A, B) next to the middle of AB, on P's side, so that the angles at A
        // and B are about half a degree.
        let t = s.tris[40];
        let pos: [Vec3; 3] = std::array::from_fn(|k| s.bx.image(s.r[t.v[k] as usize], t.shift[k]));
        let (p, a, b) = (pos[0], pos[1], pos[2]);
        let mid = [
            (a[0] + b[0]) / 2.0,
            (a[1] + b[1]) / 2.0,
            (a[2] + b[2]) / 2.0,
        ];
        let towards = crate::geometry::sub(p, mid);
        let half_ab = norm(crate::geometry::sub(b, a)) / 2.0;
        let off = half_ab * (0.5f64).to_radians().tan() / norm(towards);
        let o = s.bx.offset(t.shift[0]);
        s.r[t.v[0] as usize] = [
            mid[0] + off * towards[0] - o[0],
            mid[1] + off * towards[1] - o[1],
            mid[2] + off * towards[2],
        ];
        for q in s.r.iter_mut() {
            q[2] += rng.random_range(-0.05..0.05);
        }
        crate::forces::test_support::rewrap(&mut s);
        let min_angle = s
            .tris
            .iter()
            .map(|t| {
                let q: [Vec3; 3] =
                    std::array::from_fn(|k| s.bx.image(s.r[t.v[k] as usize], t.shift[k]));
                (0..3)
                    .map(|k| {
                        let u = crate::geometry::sub(q[(k + 1) % 3], q[k]);
                        let v = crate::geometry::sub(q[(k + 2) % 3], q[k]);
                        norm(cross(u, v)).atan2(dot(u, v))
                    })
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(f64::INFINITY, f64::min);
        println!("smallest angle {:.3} degrees", min_angle.to_degrees());
        assert!(min_angle.to_degrees() < 1.0);
        assert!(min_abs_g(&s) > 1e-4);
        for alpha in [1.01, 1.5] {
            let err = fd_check(
                &s,
                &BendingParams {
                    alpha,
                    ..Default::default()
                },
            );
            println!("thin triangle, alpha {alpha}: rel error {err:.2e}");
            assert!(err <= 1e-6);
        }
    }

    #[test]
    fn tall_spike_on_a_flat_sheet() {
        let mut s = triangular_sheet(8, 10);
        s.r[34][2] += 1.0;
        let (f, _, g, _) = forces(&s, &BendingParams::default());
        assert!(f.iter().flatten().all(|x| x.is_finite()));
        assert!(g[34] > 0.5, "the spike is elliptic: G = {}", g[34]);
        // The force pulls the spike down.
        assert!(f[34][2] < -1.0);
        for alpha in [1.01, 1.25, 2.0] {
            let err = fd_check(
                &s,
                &BendingParams {
                    alpha,
                    ..Default::default()
                },
            );
            println!("spike, alpha {alpha}: rel error {err:.2e}");
            assert!(err <= 1e-6);
        }
    }

    #[test]
    fn flat_triangular_lattice_has_no_curvature_and_no_force() {
        let s = triangular_sheet(8, 10);
        for alpha in [1.0, 1.01, 1.5] {
            let (f, u, g, a) = forces(
                &s,
                &BendingParams {
                    alpha,
                    ..Default::default()
                },
            );
            let gmax = g.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            println!(
                "flat lattice, alpha {alpha}: max |G| {gmax:.1e}, max |F| {:.1e}",
                max_abs(&f)
            );
            assert!(gmax < 1e-12);
            assert!(max_abs(&f) < 1e-12);
            assert!(u < 1e-12);
            for aj in a {
                assert!((aj - 3f64.sqrt() / 2.0).abs() < 1e-14, "hexagon area {aj}");
            }
        }
    }

    #[test]
    fn exactly_flat_vertices_take_sgn_zero() {
        // Integer coordinates, angles of 45 and 90 degrees: phi_j = 2 pi exactly in floating point.
        let s = square_sheet(6, 6);
        let (f, u, g, a) = forces(&s, &BendingParams::default());
        assert!(g.iter().all(|&x| x == 0.0), "{g:?}");
        assert!(a.iter().all(|&x| (x - 1.0).abs() < 1e-15));
        assert_eq!(u, 0.0);
        assert!(
            f.iter().flatten().all(|&x| x == 0.0),
            "sgn(0) = 0 gives exactly no force"
        );
        // alpha = 1: |G| has a kink at 0; the chosen subgradient is 0, still exactly.
        let (f, _, _, _) = forces(
            &s,
            &BendingParams {
                alpha: 1.0,
                ..Default::default()
            },
        );
        assert!(f.iter().flatten().all(|&x| x == 0.0));
        // Raise one node: the vertices far from it keep G = 0 exactly, the forces are finite and correct.
        let mut s = square_sheet(6, 6);
        s.r[14][2] = 0.4;
        let (f, _, g, _) = forces(&s, &BendingParams::default());
        assert!(g.iter().filter(|&&x| x == 0.0).count() > 20);
        assert!(f.iter().flatten().all(|x| x.is_finite()));
        let err = fd_check(&s, &BendingParams::default());
        println!("square sheet with one raised node: rel error {err:.2e}");
        assert!(err <= 1e-6);
    }

    #[test]
    fn gauss_bonnet_on_the_torus() {
        for seed in 10..13 {
            let s = perturbed_sheet(seed);
            let n = s.r.len();
            let (mut phi, mut a) = (vec![0.0; n], vec![0.0; n]);
            angle_sums_and_areas(&s.r, &s.bx, &s.tris, &mut phi, &mut a).unwrap();
            let total_k: f64 = phi.iter().map(|p| 2.0 * PI - p).sum();
            let max_k = phi.iter().map(|p| (2.0 * PI - p).abs()).fold(0.0, f64::max);
            println!("sum K = {total_k:.2e} (max |K_j| = {max_k:.3})");
            assert!(max_k > 0.05);
            assert!(total_k.abs() < 1e-11);
            // grad_i sum_j K_j = -sum_j grad_i phi_j vanishes at every node.
            let mut out = vec![[0.0; 3]; n];
            add_curvature_gradients(&s.r, &s.bx, &s.tris, &vec![[-1.0, 0.0]; n], &mut out).unwrap();
            assert!(max_abs(&out) < 1e-12);
            // sum_j A_j is the total area, whose gradient is not zero: the same check on it must fail.
            let mut out = vec![[0.0; 3]; n];
            add_curvature_gradients(&s.r, &s.bx, &s.tris, &vec![[0.0, 1.0]; n], &mut out).unwrap();
            assert!(max_abs(&out) > 1e-2);
        }
    }

    #[test]
    fn weighted_angle_and_area_gradients_match_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let s = perturbed_sheet(20);
        let n = s.r.len();
        let coef: Vec<[f64; 2]> = (0..n)
            .map(|_| [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)])
            .collect();
        let mut out = vec![[0.0; 3]; n];
        add_curvature_gradients(&s.r, &s.bx, &s.tris, &coef, &mut out).unwrap();
        // out is +grad of W = sum a_j phi_j + b_j A_j; fd_forces gives -grad.
        let (mut phi, mut a) = (vec![0.0; n], vec![0.0; n]);
        let w = |x: &[Vec3]| {
            angle_sums_and_areas(x, &s.bx, &s.tris, &mut phi, &mut a).unwrap();
            -(0..n)
                .map(|j| coef[j][0] * phi[j] + coef[j][1] * a[j])
                .sum::<f64>()
        };
        let all: Vec<usize> = (0..n).collect();
        let err = rel_error(&fd_forces(&s.r, &all, H, w), &out);
        println!("weighted gradients: rel error {err:.2e}");
        assert!(err <= 1e-6);
    }

    #[test]
    fn translation_and_rewrapping_leave_forces_unchanged() {
        let s = perturbed_sheet(30);
        let (f, u, _, _) = forces(&s, &BendingParams::default());
        let scale = max_abs(&f);
        // The forces of a translation-invariant energy sum to zero.
        let sum = f
            .iter()
            .fold([0.0; 3], |a, b| [a[0] + b[0], a[1] + b[1], a[2] + b[2]]);
        assert!(norm(sum) < 1e-12 * scale * f.len() as f64);
        for t in [[0.37, -1.9, 0.5], [4.0, 4.33, -3.0], [-11.3, 0.1, 100.0]] {
            let mut m = s.clone();
            translate(&mut m, t);
            let (g, v, _, _) = forces(&m, &BendingParams::default());
            let diff = f
                .iter()
                .zip(&g)
                .flat_map(|(a, b)| (0..3).map(move |d| (a[d] - b[d]).abs()))
                .fold(0.0, f64::max);
            println!("translation {t:?}: max force change {diff:.1e} (max |F| {scale:.2})");
            assert!(diff <= 1e-10 * scale);
            assert!((u - v).abs() <= 1e-10 * u);
        }
    }

    #[test]
    fn degenerate_triangles_are_an_error_and_write_nothing() {
        let bx = PeriodicBox::new(10.0, 10.0);
        let tri = PeriodicTriangle {
            v: [0, 1, 2],
            shift: [[0, 0]; 3],
        };
        let p = BendingParams::default();
        for r in [
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]], // collinear
            vec![[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 1.0, 0.0]], // coincident corners
            vec![[0.0, 0.0, 0.0], [1.0, f64::NAN, 0.0], [1.0, 1.0, 0.0]],
        ] {
            let mut f = vec![[3.0; 3]; 3];
            let (mut g, mut a, mut c) = (vec![5.0; 3], vec![5.0; 3], vec![[5.0; 2]; 3]);
            let res = bending_forces(&r, &bx, &[tri], &p, &mut g, &mut a, &mut c, &mut f);
            assert_eq!(res, Err(ForceError::DegenerateTriangle { triangle: 0 }));
            assert_eq!(f, vec![[3.0; 3]; 3]);
            assert!(g.iter().chain(&a).all(|x| !x.is_nan()));
            let mut out = vec![[3.0; 3]; 3];
            assert!(add_curvature_gradients(&r, &bx, &[tri], &[[1.0, 1.0]; 3], &mut out).is_err());
            assert_eq!(out, vec![[3.0; 3]; 3]);
        }
        let r = vec![[0.0; 3]; 3];
        let bad = PeriodicTriangle {
            v: [0, 1, 3],
            shift: [[0, 0]; 3],
        };
        let (mut g, mut a) = (vec![0.0; 3], vec![0.0; 3]);
        assert_eq!(
            curvature(&r, &bx, &[bad], &mut g, &mut a),
            Err(ForceError::NodeOutOfRange { item: 0, node: 3 })
        );
    }

    #[test]
    fn parameters_are_validated() {
        let ok = BendingParams::default();
        assert!(ok.validate().is_ok());
        assert!(BendingParams { alpha: 0.9, ..ok }.validate().is_err());
        assert!(BendingParams {
            alpha: 0.9,
            law: BendingLaw::Smoothed { delta: 0.1 },
            ..ok
        }
        .validate()
        .is_ok());
        assert!(BendingParams {
            law: BendingLaw::Smoothed { delta: 0.0 },
            ..ok
        }
        .validate()
        .is_err());
        assert!(BendingParams {
            beta: f64::NAN,
            ..ok
        }
        .validate()
        .is_err());
        assert_eq!(ok.energy_derivative(0.0), 0.0);
        assert_eq!(ok.energy_derivative(-0.0), 0.0);
        assert!((ok.energy_derivative(-2.0) + 1.01 * 4.0 * 2f64.powf(0.01)).abs() < 1e-14);
        // The fused evaluation agrees with the two separate ones, for both laws and at 0.
        let sm = BendingParams {
            law: BendingLaw::Smoothed { delta: 0.2 },
            ..ok
        };
        for p in [
            ok,
            sm,
            BendingParams { alpha: 1.0, ..ok },
            BendingParams { alpha: 2.0, ..ok },
        ] {
            for g in [-3.0, -0.1, 0.0, 1e-9, 0.7, 12.0] {
                let (u, d) = p.energy_and_derivative(g);
                assert!(
                    (u - p.energy(g)).abs() <= 1e-14 * u.abs().max(1e-300),
                    "{p:?} {g}"
                );
                assert!(
                    (d - p.energy_derivative(g)).abs() <= 1e-14 * d.abs(),
                    "{p:?} {g}"
                );
            }
        }
    }

    #[test]
    fn nodes_off_the_surface_have_zero_curvature() {
        let mut s = triangular_sheet(4, 4);
        s.r.push([1.0, 1.0, -1.0]); // a stromal node: on no triangle
        let (f, _, g, a) = forces(&s, &BendingParams::default());
        assert_eq!((g[16], a[16], f[16]), (0.0, 0.0, [0.0; 3]));
    }
}
