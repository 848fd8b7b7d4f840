//! Linear springs on the edges of the triangulation (MODEL.md, "Springs" and "Ghosts").
//!
//! ```text
//! F_i = sum_n k p_in (|r_in| - s_in) r_in / |r_in|,      r_in = r_n + offset(shift) - r_i
//! U_s = sum_{cell-cell edges} k p (|r| - s)^2 / 2
//! ```
//! summed over the edges with `|r| < cutoff` only (`cutoff = 1.5`, from the published code). `p = p_same = 1`
//! for epithelial-epithelial and stromal-stromal, `p = p_diff = 0.5` for epithelial-stromal; `k = 20`;
//! `s` per edge from the caller (see [`super::rest_length`]).
//!
//! **The cutoff makes `U_s` discontinuous**: an edge at or beyond the cutoff contributes nothing, energy
//! included, so as an edge crosses `|r| = cutoff` the energy jumps by `k p (cutoff - s)^2 / 2` (2.5 for
//! `k = 20, p = 1, s = 1`) while the force jumps from `k p (cutoff - s)` to 0. `F = -grad U_s` holds
//! everywhere except on that set. This is the published code's model; it is kept, not smoothed.
//!
//! **Ghosts are passive.** An edge between two cells acts on both ends. An edge with a ghost end acts on
//! its ghost end(s) only, with `k_ghost = 15`, `s = 1`, `p = 1` (the rest-length slice is not read for it):
//! the cell end feels nothing. A ghost-cell spring therefore breaks Newton's third law, and the force on a
//! ghost is *not the gradient of any energy the cells see*: it is `-grad_g` of the ghost's own
//! `sum_{edges at g} k_ghost (|r| - 1)^2 / 2` with the other ends held fixed, and no total energy exists
//! for the mixed system. [`spring_forces`] returns `U_s` over cell-cell edges only. A ghost-ghost edge
//! acts on both ghosts (each feels the springs "from all its neighbours").

use super::{check_len, ForceError, KindCode, NodeKind};
use crate::geometry::{dot, sub, PeriodicBox, PeriodicEdge, Vec3};

/// Spring parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpringParams {
    /// Spring constant of cell-cell edges, `k`. Default 20.
    pub k: f64,
    /// Adhesion factor between cells of the same kind, `p_same`. Default 1.
    pub p_same: f64,
    /// Adhesion factor between an epithelial and a stromal cell, `p_diff`. Default 0.5.
    pub p_diff: f64,
    /// Edges at least this long exert no force and hold no energy. Default 1.5.
    pub cutoff: f64,
    /// Spring constant of the springs acting on ghosts, `k_ghost`. Default 15.
    pub k_ghost: f64,
}

impl Default for SpringParams {
    fn default() -> Self {
        SpringParams {
            k: 20.0,
            p_same: 1.0,
            p_diff: 0.5,
            cutoff: 1.5,
            k_ghost: 15.0,
        }
    }
}

impl SpringParams {
    /// Checks the domain: `k, p_same, p_diff, k_ghost` finite and `>= 0`, `cutoff > 0` (possibly infinite,
    /// meaning no cutoff).
    pub fn validate(&self) -> Result<(), ForceError> {
        let nonneg = |x: f64| x.is_finite() && x >= 0.0;
        if !nonneg(self.k) {
            return Err(ForceError::InvalidParameter { name: "k" });
        }
        if !nonneg(self.p_same) {
            return Err(ForceError::InvalidParameter { name: "p_same" });
        }
        if !nonneg(self.p_diff) {
            return Err(ForceError::InvalidParameter { name: "p_diff" });
        }
        if !nonneg(self.k_ghost) {
            return Err(ForceError::InvalidParameter { name: "k_ghost" });
        }
        if self.cutoff.is_nan() || self.cutoff <= 0.0 {
            return Err(ForceError::InvalidParameter { name: "cutoff" });
        }
        Ok(())
    }

    /// The adhesion factor `p` between two cells of kinds `a` and `b`.
    #[inline]
    pub fn adhesion(&self, a: NodeKind, b: NodeKind) -> f64 {
        if a == b {
            self.p_same
        } else {
            self.p_diff
        }
    }
}

/// Validates lengths, parameters, kinds and edge indices, so that the loops cannot fail on them.
fn validate<K: KindCode>(
    n: usize,
    kinds: &[K],
    edges: &[PeriodicEdge],
    rest: &[f64],
    params: &SpringParams,
) -> Result<(), ForceError> {
    params.validate()?;
    check_len("kinds", kinds.len(), n)?;
    check_len("rest", rest.len(), edges.len())?;
    for (node, k) in kinds.iter().enumerate() {
        if NodeKind::from_code(k.code()).is_none() {
            return Err(ForceError::InvalidKind {
                node,
                code: k.code(),
            });
        }
    }
    for (e, edge) in edges.iter().enumerate() {
        for node in [edge.i as usize, edge.j as usize] {
            if node >= n {
                return Err(ForceError::NodeOutOfRange { item: e, node });
            }
        }
    }
    Ok(())
}

#[inline]
fn kind_of<K: KindCode>(kinds: &[K], i: usize) -> NodeKind {
    // Validated before any loop that calls this.
    NodeKind::from_code(kinds[i].code()).unwrap_or(NodeKind::Ghost)
}

/// The vector `r_in` of an edge, its length, or the reason it has no force. `Ok(None)`: beyond the cutoff.
#[inline]
fn edge_vector(
    r: &[Vec3],
    bx: &PeriodicBox,
    edge: &PeriodicEdge,
    e: usize,
    cutoff: f64,
) -> Result<Option<(Vec3, f64)>, ForceError> {
    let d = sub(bx.image(r[edge.j as usize], edge.shift), r[edge.i as usize]);
    let len = dot(d, d).sqrt();
    if !len.is_finite() {
        return Err(ForceError::NonFiniteEdge { edge: e });
    }
    if len >= cutoff {
        return Ok(None);
    }
    if len == 0.0 {
        return Err(ForceError::ZeroLengthEdge { edge: e });
    }
    Ok(Some((d, len)))
}

/// Adds the spring forces of all `edges` into `forces` (cells from cell-cell edges, ghosts from every edge
/// at a ghost; see the module doc) and returns the cell-cell energy `U_s`.
///
/// `rest[e]` is the rest length of edge `e` (read for cell-cell edges only). `kinds[i]` codes node `i`'s
/// kind (`0` ghost, `1` stromal, `2` epithelial).
///
/// Errors: parameter, length, kind and index errors are reported before `forces` is touched. An edge of
/// zero or non-finite length shorter than the cutoff ([`ForceError::ZeroLengthEdge`],
/// [`ForceError::NonFiniteEdge`]) is found in the loop: `forces` then holds a partial sum and must be
/// discarded. No allocation.
pub fn spring_forces<K: KindCode>(
    r: &[Vec3],
    bx: &PeriodicBox,
    kinds: &[K],
    edges: &[PeriodicEdge],
    rest: &[f64],
    params: &SpringParams,
    forces: &mut [Vec3],
) -> Result<f64, ForceError> {
    let n = r.len();
    validate(n, kinds, edges, rest, params)?;
    check_len("forces", forces.len(), n)?;
    let mut energy = 0.0;
    for (e, edge) in edges.iter().enumerate() {
        let Some((d, len)) = edge_vector(r, bx, edge, e, params.cutoff)? else {
            continue;
        };
        let (i, j) = (edge.i as usize, edge.j as usize);
        let (ki, kj) = (kind_of(kinds, i), kind_of(kinds, j));
        // Force on i along d = r_j - r_i is +f d; on j it is -f d.
        let (f, act_i, act_j) = match (ki.is_cell(), kj.is_cell()) {
            (true, true) => {
                let kp = params.k * params.adhesion(ki, kj);
                let stretch = len - rest[e];
                energy += 0.5 * kp * stretch * stretch;
                (kp * stretch / len, true, true)
            }
            // At least one ghost end: only ghost ends feel the edge (k_ghost, s = 1, p = 1).
            (i_is_cell, j_is_cell) => (params.k_ghost * (len - 1.0) / len, !i_is_cell, !j_is_cell),
        };
        if act_i {
            let fi = &mut forces[i];
            fi[0] += f * d[0];
            fi[1] += f * d[1];
            fi[2] += f * d[2];
        }
        if act_j {
            let fj = &mut forces[j];
            fj[0] -= f * d[0];
            fj[1] -= f * d[1];
            fj[2] -= f * d[2];
        }
    }
    Ok(energy)
}

/// The cell-cell spring energy `U_s = sum k p (|r| - s)^2 / 2` over the edges shorter than the cutoff whose
/// two ends are cells (ghost edges hold no energy the cells see). Same inputs and errors as
/// [`spring_forces`].
pub fn spring_energy<K: KindCode>(
    r: &[Vec3],
    bx: &PeriodicBox,
    kinds: &[K],
    edges: &[PeriodicEdge],
    rest: &[f64],
    params: &SpringParams,
) -> Result<f64, ForceError> {
    validate(r.len(), kinds, edges, rest, params)?;
    let mut energy = 0.0;
    for (e, edge) in edges.iter().enumerate() {
        let (ki, kj) = (
            kind_of(kinds, edge.i as usize),
            kind_of(kinds, edge.j as usize),
        );
        if !(ki.is_cell() && kj.is_cell()) {
            continue;
        }
        let Some((_, len)) = edge_vector(r, bx, edge, e, params.cutoff)? else {
            continue;
        };
        // `0.5 * (k p) * ...`, as `spring_forces` and the plan sum it: the same bits.
        let kp = params.k * params.adhesion(ki, kj);
        let stretch = len - rest[e];
        energy += 0.5 * kp * stretch * stretch;
    }
    Ok(energy)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::forces::test_support::{fd_forces, lattice_3d, max_abs, perturb, rel_error, System};
    use crate::geometry::norm;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Step of the central differences: coordinates are O(1-10) and forces O(1-10), so the truncation
    /// error (h^2) and the rounding error (eps U / h) are both below 1e-9 relative.
    const H: f64 = 1e-6;

    fn random_rest(s: &System, rng: &mut impl Rng) -> Vec<f64> {
        s.edges.iter().map(|_| rng.random_range(0.6..1.1)).collect()
    }

    fn forces(s: &System, rest: &[f64], p: &SpringParams) -> (Vec<Vec3>, f64) {
        let mut f = vec![[0.0; 3]; s.r.len()];
        let u = spring_forces(&s.r, &s.bx, &s.kinds, &s.edges, rest, p, &mut f).unwrap();
        (f, u)
    }

    /// Asserts that no edge is within `margin` of the cutoff, where the energy jumps and a finite
    /// difference would be meaningless; and that some edges are beyond it (so the cutoff is exercised).
    fn assert_clear_of_cutoff(s: &System, cutoff: f64, margin: f64) -> usize {
        let mut beyond = 0;
        for e in &s.edges {
            let d = crate::geometry::sub(s.bx.image(s.r[e.j as usize], e.shift), s.r[e.i as usize]);
            let l = norm(d);
            assert!(
                (l - cutoff).abs() > margin,
                "edge length {l} too close to the cutoff"
            );
            beyond += (l >= cutoff) as usize;
        }
        beyond
    }

    #[test]
    fn cell_forces_are_minus_the_gradient_of_u_s() {
        let p = SpringParams::default();
        for seed in 0..3 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut s = lattice_3d(6, 6, 3, 1); // ghosts, two stromal layers, epithelium, ghosts
            perturb(&mut s, &mut rng, 0.25);
            let rest = random_rest(&s, &mut rng);
            let beyond = assert_clear_of_cutoff(&s, p.cutoff, 1e-5);
            let (f, u) = forces(&s, &rest, &p);
            let e = |x: &[Vec3]| spring_energy(x, &s.bx, &s.kinds, &s.edges, &rest, &p).unwrap();
            assert!((u - e(&s.r)).abs() <= 1e-12 * u);
            assert_eq!(
                u.to_bits(),
                e(&s.r).to_bits(),
                "energy and forces sum the same terms"
            );
            let cells: Vec<usize> = (0..s.r.len()).filter(|&i| s.kinds[i] != 0).collect();
            let fd = fd_forces(&s.r, &cells, H, e);
            let err = rel_error(&fd, &f);
            println!("seed {seed}: springs, rel error {err:.2e}, {beyond} edges beyond the cutoff");
            assert!(err <= 1e-6, "relative error {err}");
        }
    }

    #[test]
    fn ghost_force_is_the_gradient_of_its_own_springs_only() {
        let p = SpringParams::default();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut s = lattice_3d(6, 6, 2, 1);
        perturb(&mut s, &mut rng, 0.25);
        let rest = random_rest(&s, &mut rng); // must not be read for ghost edges
        assert_clear_of_cutoff(&s, p.cutoff, 1e-5);
        let (f, _) = forces(&s, &rest, &p);
        let ghosts: Vec<usize> = (0..s.r.len()).filter(|&i| s.kinds[i] == 0).collect();
        assert!(!ghosts.is_empty());
        for &g in &ghosts {
            // The ghost's own energy, with every other node held fixed.
            let own = |x: &[Vec3]| {
                let mut u = 0.0;
                for e in s
                    .edges
                    .iter()
                    .filter(|e| e.i as usize == g || e.j as usize == g)
                {
                    let l = norm(crate::geometry::sub(
                        s.bx.image(x[e.j as usize], e.shift),
                        x[e.i as usize],
                    ));
                    if l < p.cutoff {
                        u += 0.5 * p.k_ghost * (l - 1.0) * (l - 1.0);
                    }
                }
                u
            };
            let fd = fd_forces(&s.r, &[g], H, own);
            let err = (0..3)
                .map(|d| (fd[0].1[d] - f[g][d]).abs())
                .fold(0.0, f64::max);
            assert!(
                err <= 1e-6 * norm(f[g]).max(1.0),
                "ghost {g}: {:?} vs {:?}",
                fd[0].1,
                f[g]
            );
        }
    }

    #[test]
    fn cells_feel_nothing_from_ghosts() {
        let p = SpringParams::default();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut s = lattice_3d(6, 6, 2, 1);
        perturb(&mut s, &mut rng, 0.25);
        let rest = vec![1.0; s.edges.len()];
        let (f, _) = forces(&s, &rest, &p);
        // Move every ghost far away (but below the cutoff it stays connected to nothing new): the cell
        // forces must not change at all.
        let mut moved = s.clone();
        for (i, q) in moved.r.iter_mut().enumerate() {
            if s.kinds[i] == 0 {
                q[2] += 0.3;
            }
        }
        let (g, _) = forces(&moved, &rest, &p);
        let mut ghost_changed = false;
        for i in 0..s.r.len() {
            if s.kinds[i] != 0 {
                assert_eq!(f[i], g[i], "cell {i} felt a ghost");
            } else {
                ghost_changed |= f[i] != g[i];
            }
        }
        assert!(ghost_changed);
    }

    #[test]
    fn newton_third_law_on_cells() {
        let p = SpringParams::default();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut s = lattice_3d(8, 10, 3, 0); // cells only
        perturb(&mut s, &mut rng, 0.25);
        let rest = random_rest(&s, &mut rng);
        let (f, _) = forces(&s, &rest, &p);
        let mut sum = [0.0; 3];
        for fi in &f {
            for d in 0..3 {
                sum[d] += fi[d];
            }
        }
        let scale = max_abs(&f);
        println!("sum of spring forces {sum:?}, max |F| {scale:.3}");
        assert!(scale > 1.0);
        assert!(norm(sum) <= 1e-12 * scale * f.len() as f64);
        // With ghosts the law is broken on purpose: the same check must then fail.
        let mut s = lattice_3d(8, 10, 3, 1);
        perturb(&mut s, &mut rng, 0.25);
        let (f, _) = forces(&s, &vec![1.0; s.edges.len()], &p);
        let total: Vec3 = f
            .iter()
            .fold([0.0; 3], |a, b| [a[0] + b[0], a[1] + b[1], a[2] + b[2]]);
        assert!(norm(total) > 1e-3);
    }

    #[test]
    fn published_lattice_is_at_rest() {
        let p = SpringParams::default();
        let s = lattice_3d(8, 10, 3, 1);
        let (f, u) = forces(&s, &vec![1.0; s.edges.len()], &p);
        println!(
            "lattice: {} nodes, {} edges, max |F| {:.2e}",
            s.r.len(),
            s.edges.len(),
            max_abs(&f)
        );
        // 14 neighbours each (6 in the layer, 4 above, 4 below), less 4 per node of the two outer layers.
        assert_eq!(2 * s.edges.len(), 14 * s.r.len() - 4 * 2 * 80);
        assert!(max_abs(&f) < 1e-12);
        // At rest but not unstrained: the inter-layer springs are 0.89 and 1.14 long.
        assert!(u > 1.0);
        // A wrong layer spacing is not at rest: the check can fail.
        let mut t = s.clone();
        t.r.iter_mut().for_each(|q| q[2] *= 1.01);
        let (f, _) = forces(&t, &vec![1.0; t.edges.len()], &p);
        assert!(max_abs(&f) > 1e-3);
    }

    fn pair(len: f64, kinds: [u8; 2]) -> (Vec<Vec3>, Vec<u8>, Vec<PeriodicEdge>) {
        (
            vec![[0.0; 3], [len, 0.0, 0.0]],
            kinds.to_vec(),
            vec![PeriodicEdge {
                i: 0,
                j: 1,
                shift: [0, 0],
            }],
        )
    }

    #[test]
    fn cutoff_adhesion_and_ghost_rules_on_one_edge() {
        let p = SpringParams::default();
        let bx = PeriodicBox::new(10.0, 10.0);
        let run = |len: f64, kinds: [u8; 2], s: f64| {
            let (r, k, e) = pair(len, kinds);
            let mut f = vec![[0.0; 3]; 2];
            let u = spring_forces(&r, &bx, &k, &e, &[s], &p, &mut f).unwrap();
            (f, u)
        };
        // Stretched epithelial pair: attraction k (l - s) on each.
        let (f, u) = run(1.2, [2, 2], 1.0);
        assert!((f[0][0] - 20.0 * 0.2).abs() < 1e-12 && (f[1][0] + 20.0 * 0.2).abs() < 1e-12);
        assert!((u - 0.5 * 20.0 * 0.04).abs() < 1e-12);
        // Epithelial-stromal: p = 0.5; stromal-stromal: p = 1.
        let (f, _) = run(1.2, [2, 1], 1.0);
        assert!((f[0][0] - 10.0 * 0.2).abs() < 1e-12);
        let (f, _) = run(1.2, [1, 1], 1.0);
        assert!((f[0][0] - 20.0 * 0.2).abs() < 1e-12);
        // Rest length from the caller.
        let (f, _) = run(1.2, [2, 2], 0.5);
        assert!((f[0][0] - 20.0 * 0.7).abs() < 1e-12);
        // Just inside the cutoff: full force; at and beyond it: nothing, energy included.
        let (f, u) = run(1.5 - 1e-12, [2, 2], 1.0);
        assert!((f[0][0] - 10.0).abs() < 1e-9 && (u - 2.5).abs() < 1e-9);
        for len in [1.5, 1.5 + 1e-12, 2.0] {
            let (f, u) = run(len, [2, 2], 1.0);
            assert_eq!((f, u), (vec![[0.0; 3]; 2], 0.0), "len {len}");
        }
        // Ghost-cell: only the ghost moves, with k_ghost, s = 1 whatever rest says; no energy.
        let (f, u) = run(1.2, [0, 2], 0.3);
        assert!((f[0][0] - 15.0 * 0.2).abs() < 1e-12 && f[1] == [0.0; 3] && u == 0.0);
        let (f, u) = run(1.2, [1, 0], 0.3);
        assert!(f[0] == [0.0; 3] && (f[1][0] + 15.0 * 0.2).abs() < 1e-12 && u == 0.0);
        // Ghost-ghost: both ghosts.
        let (f, u) = run(0.8, [0, 0], 0.3);
        assert!(
            (f[0][0] + 15.0 * 0.2).abs() < 1e-12
                && (f[1][0] - 15.0 * 0.2).abs() < 1e-12
                && u == 0.0
        );
    }

    #[test]
    fn periodic_image_and_i32_kinds() {
        let p = SpringParams::default();
        let bx = PeriodicBox::new(4.0, 3.0);
        // Node 1 at x = 3.9 is joined to node 0 at x = 0.1 through the image shift -1: length 0.2 + 1 ... no,
        // the image of node 1 is at 3.9 - 4 = -0.1, so the edge is 0.2 long.
        let r = vec![[0.1, 1.0, 0.0], [3.9, 1.0, 0.5]];
        let e = [PeriodicEdge {
            i: 0,
            j: 1,
            shift: [-1, 0],
        }];
        let mut f8 = vec![[0.0; 3]; 2];
        let mut f32 = vec![[0.0; 3]; 2];
        spring_forces(&r, &bx, &[2u8, 2], &e, &[1.0], &p, &mut f8).unwrap();
        spring_forces(&r, &bx, &[2i32, 2], &e, &[1.0], &p, &mut f32).unwrap();
        assert_eq!(f8, f32);
        let l = (0.04f64 + 0.25).sqrt();
        let want = [20.0 * (l - 1.0) * -0.2 / l, 0.0, 20.0 * (l - 1.0) * 0.5 / l];
        for d in 0..3 {
            assert!(
                (f8[0][d] - want[d]).abs() < 1e-12,
                "{:?} vs {want:?}",
                f8[0]
            );
        }
    }

    #[test]
    fn errors_are_reported_and_validation_writes_nothing() {
        let p = SpringParams::default();
        let bx = PeriodicBox::new(10.0, 10.0);
        let sentinel = vec![[7.0; 3]; 2];
        let (r, _, e) = pair(1.2, [2, 2]);
        let mut f = sentinel.clone();
        assert_eq!(
            spring_forces(&r, &bx, &[2u8, 3], &e, &[1.0], &p, &mut f),
            Err(ForceError::InvalidKind { node: 1, code: 3 })
        );
        assert_eq!(f, sentinel);
        let bad = [PeriodicEdge {
            i: 0,
            j: 2,
            shift: [0, 0],
        }];
        assert_eq!(
            spring_forces(&r, &bx, &[2u8, 2], &bad, &[1.0], &p, &mut f),
            Err(ForceError::NodeOutOfRange { item: 0, node: 2 })
        );
        assert!(matches!(
            spring_forces(&r, &bx, &[2u8, 2], &e, &[], &p, &mut f),
            Err(ForceError::LengthMismatch { what: "rest", .. })
        ));
        let q = SpringParams { cutoff: 0.0, ..p };
        assert!(matches!(
            spring_forces(&r, &bx, &[2u8, 2], &e, &[1.0], &q, &mut f),
            Err(ForceError::InvalidParameter { .. })
        ));
        assert_eq!(f, sentinel);
        let (r, k, e) = pair(0.0, [2, 2]);
        assert_eq!(
            spring_forces(&r, &bx, &k, &e, &[1.0], &p, &mut f),
            Err(ForceError::ZeroLengthEdge { edge: 0 })
        );
        let (r, k, e) = pair(f64::NAN, [2, 2]);
        assert_eq!(
            spring_forces(&r, &bx, &k, &e, &[1.0], &p, &mut f),
            Err(ForceError::NonFiniteEdge { edge: 0 })
        );
        assert!(f.iter().flatten().all(|x| x.is_finite()));
    }
}
