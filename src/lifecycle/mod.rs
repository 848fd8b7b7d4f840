//! Cell turnover rules of MODEL.md as pure functions, and the switches a scene turns on.
//!
//! Each rule runs only when its switch is on (`Turnover`), so a scene that does not use it pays nothing.
//!
//! - Cell cycle: `T ~ U(cycle_min, cycle_max)` drawn once per cell at birth; a proliferative cell divides when
//!   its cycle progress reaches `T`.
//! - Planar division: the parent is replaced by two daughters at `r_p +- (eps/2)(cos t u + sin t v)`,
//!   `t ~ U(0, 2 pi)`, `(u, v)` an orthonormal basis of the least-squares plane through the parent and its
//!   epithelial neighbours ([`division_plane`]).
//! - Apoptosis: removal `apoptosis_duration` after onset.
//! - Anoikis: an epithelial cell with no stromal neighbour closer than the cutoff is removed at once.
//! - Renewal: each division makes one random non-apoptotic epithelial cell older than `min_death_age`
//!   apoptotic, unless an anoikis removal happened in the same step.
//! - Migration scene: proliferative region `|x - x_c| <= proliferative_half_width`, migratory up to
//!   `migratory_half_width`, death region beyond ([`region`]); in the death region a cell older than
//!   `min_death_age` with `A_j < critical_area` and no apoptotic neighbour becomes apoptotic.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use crate::geometry::Vec3;

/// Which epithelial cells cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Proliferation {
    /// None: a differentiated tissue (the relaxation experiment).
    #[default]
    Off,
    /// Every epithelial cell (the renewing tissue).
    All,
    /// By position along x: only the proliferative region cycles (the migration experiment).
    ByRegion,
}

/// The turnover switches of a scene. All off by default.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Turnover {
    pub proliferation: Proliferation,
    /// One random apoptosis per division, unless an anoikis removal happened in the same step.
    pub renewal: bool,
    /// Remove epithelial cells that lost every stromal neighbour.
    pub anoikis: bool,
    /// Density-dependent death in the death region (migration scene).
    pub density_death: bool,
}

impl Turnover {
    /// Whether any rule is on (the step then runs the event stage at all).
    pub fn any(&self) -> bool {
        self.proliferation != Proliferation::Off
            || self.renewal
            || self.anoikis
            || self.density_death
    }
}

/// Region of the migration scene for a cell at `x`, with `x_c = W/2`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Region {
    Proliferative,
    Migratory,
    Death,
}

/// `|x - x_c| <= h_p`: proliferative; `<= h_m`: migratory; beyond: death region.
pub fn region(x: f64, x_c: f64, h_p: f64, h_m: f64) -> Region {
    let d = (x - x_c).abs();
    if d <= h_p {
        Region::Proliferative
    } else if d <= h_m {
        Region::Migratory
    } else {
        Region::Death
    }
}

/// An orthonormal basis `(u, v)` of the least-squares plane through `points` (the parent first, then its
/// epithelial neighbours, all in one periodic frame): the normal is the eigenvector of the smallest
/// eigenvalue of the points' covariance. With fewer than three points, or points on a line, the plane is
/// undetermined and the horizontal plane `(x, y)` is used.
pub fn division_plane(points: &[Vec3]) -> (Vec3, Vec3) {
    let horizontal = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
    if points.len() < 3 {
        return horizontal;
    }
    let n = points.len() as f64;
    let c = points
        .iter()
        .fold(Vector3::zeros(), |a, p| a + Vector3::from(*p))
        / n;
    let mut cov = Matrix3::zeros();
    for p in points {
        let d = Vector3::from(*p) - c;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let (l0, l1) = (eig.eigenvalues[order[0]], eig.eigenvalues[order[1]]);
    // Negated comparisons on purpose: a NaN eigenvalue also takes the horizontal plane.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(l1 > 0.0) || !(l0 < l1) {
        return horizontal;
    }
    let normal = eig.eigenvectors.column(order[0]).normalize();
    // u: the in-plane direction closest to x (deterministic, smooth in the normal), v = normal x u.
    let ex = Vector3::x();
    let mut u = ex - normal * normal.dot(&ex);
    if u.norm() < 1e-6 {
        let ey = Vector3::y();
        u = ey - normal * normal.dot(&ey);
    }
    let u = u.normalize();
    let v = normal.cross(&u).normalize();
    ([u.x, u.y, u.z], [v.x, v.y, v.z])
}

/// The two daughter positions `r_p +- (eps/2)(cos t u + sin t v)`.
pub fn daughter_positions(parent: Vec3, (u, v): (Vec3, Vec3), eps: f64, t: f64) -> (Vec3, Vec3) {
    let (c, s) = (t.cos(), t.sin());
    let d = [0, 1, 2].map(|k| 0.5 * eps * (c * u[k] + s * v[k]));
    (
        [parent[0] + d[0], parent[1] + d[1], parent[2] + d[2]],
        [parent[0] - d[0], parent[1] - d[1], parent[2] - d[2]],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dot(a: Vec3, b: Vec3) -> f64 {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }

    #[test]
    fn plane_of_a_tilted_hexagon() {
        // A unit hexagon around the origin in the plane with normal (0, sin 0.3, cos 0.3).
        let nrm = [0.0, 0.3f64.sin(), 0.3f64.cos()];
        let e1 = [1.0, 0.0, 0.0];
        let e2 = [0.0, 0.3f64.cos(), -0.3f64.sin()];
        let mut pts = vec![[0.0; 3]];
        for k in 0..6 {
            let a = k as f64 * std::f64::consts::PI / 3.0;
            pts.push([0, 1, 2].map(|d| a.cos() * e1[d] + a.sin() * e2[d]));
        }
        let (u, v) = division_plane(&pts);
        assert!((dot(u, u) - 1.0).abs() < 1e-12 && (dot(v, v) - 1.0).abs() < 1e-12);
        assert!(dot(u, v).abs() < 1e-12);
        assert!(
            dot(u, nrm).abs() < 1e-12 && dot(v, nrm).abs() < 1e-12,
            "{u:?} {v:?}"
        );
    }

    #[test]
    fn daughters_are_eps_apart_in_the_plane() {
        let (u, v) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        let (a, b) = daughter_positions([1.0, 2.0, 3.0], (u, v), 0.1, 0.7);
        let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        assert!((dot(d, d).sqrt() - 0.1).abs() < 1e-15);
        assert_eq!(a[2], 3.0);
        assert!(((a[0] + b[0]) / 2.0 - 1.0).abs() < 1e-15);
    }

    #[test]
    fn degenerate_plane_falls_back_to_horizontal() {
        assert_eq!(
            division_plane(&[[0.0; 3], [1.0, 0.0, 0.0]]).0,
            [1.0, 0.0, 0.0]
        );
        let line = [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [2.0, 2.0, 0.0]];
        assert_eq!(division_plane(&line).1, [0.0, 1.0, 0.0]);
    }

    #[test]
    fn regions_follow_the_paper_table() {
        assert_eq!(region(6.0, 6.0, 1.5, 5.5), Region::Proliferative);
        assert_eq!(region(7.5, 6.0, 1.5, 5.5), Region::Proliferative);
        assert_eq!(region(7.6, 6.0, 1.5, 5.5), Region::Migratory);
        assert_eq!(region(0.4, 6.0, 1.5, 5.5), Region::Death);
    }
}
