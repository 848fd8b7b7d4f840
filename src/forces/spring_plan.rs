//! The spring forces of [`super::spring`], prepared once per connectivity for repeated evaluation.
//!
//! Same model, same formulas (see [`super::spring`]):
//! ```text
//! F_i = sum_n k p_in (|r_in| - s_in) r_in / |r_in|,      r_in = r_n + offset(shift) - r_i
//! U_s = sum_{cell-cell edges} k p (|r| - s)^2 / 2,       edges with |r| < cutoff only
//! ```
//! with ghost ends acted on alone (`k_ghost`, `s = 1`, `p = 1`). What [`SpringPlan::new`] does once, and
//! [`super::spring::spring_forces`] does on every call:
//! - validates the parameters, the kinds and the edge indices;
//! - splits the edges into the cell-cell edges (both ends act, a byte per edge naming its `k p`) and the
//!   edges with a ghost end (only ghost ends act, a flag per end), each list in the edges' own order, so
//!   that the evaluation loop never looks at a kind. A list holds each edge's index in the edge list, not
//!   a copy of its nodes and shift: an evaluation reads them from the list the plan was made from,
//!   passed again (at 10^5 nodes the copies were 106 bytes per node; measured here, the evaluation of
//!   `[12,14,3,1]` 61 -> 65-66 us and a remake 47 -> 26 us; at 10^5 nodes 77-79 -> 84 and 60 -> 34-35
//!   ns per node, and a moving tissue's plan is remade whenever its edges change).
//!
//! An evaluation is then the reference's loop with nothing left to decide, four edges measured at a time.
//! (Tried and measured slower on the benchmark machine, an AMD EPYC of 2017: a structure-of-arrays pass in
//! chunks, whose square roots and divisions the compiler vectorises; keeping the running force of the
//! edges' common first node in registers. The loads and stores, not the divisions, bound this loop.)
//!
//! **The result is bitwise that of [`super::spring::spring_forces`]** on the same input: every force entry
//! receives the same terms, computed by the same operations, in the same order. A cell receives terms from
//! cell-cell edges only and a ghost from edges with a ghost end only, so splitting the edge list in two
//! while keeping each list in order does not reorder any node's sum; the energy is the same sequential sum.
//! Errors are the same too (the first offending edge in the edges' order), with `forces` holding a partial
//! sum that must be discarded, as there.

use super::spring::SpringParams;
use super::{check_len, ForceError, KindCode, NodeKind};
use crate::geometry::{PeriodicBox, PeriodicEdge, Vec3};

/// The rest lengths `s` of an evaluation.
#[derive(Clone, Copy, Debug)]
pub enum RestLengths<'a> {
    /// The same `s` for every cell-cell edge (the common case: no sisters growing, no apoptosis).
    Uniform(f64),
    /// `s` per edge, indexed as the edge list the plan was made from.
    PerEdge(&'a [f64]),
}

/// One list of edges in structure-of-arrays form, in the order of the original list.
#[derive(Clone, Debug, Default)]
struct EdgeList {
    /// A byte per edge. Cell-cell list: 1 when both ends are of the same kind, else 0. Ghost list: bit 0
    /// set when end `i` acts, bit 1 when end `j` acts.
    flag: Vec<u8>,
    /// The spring constant of an edge is `k[flag & 3]`: `[k p_diff, k p_same, 0, 0]` (cell-cell) or
    /// `[0, k_ghost, k_ghost, k_ghost]` (a byte per edge instead of the constant itself: at 10^5
    /// nodes 55 bytes per node less).
    k: [f64; 4],
    /// Index in the original edge list: its nodes and shift are read there (not copied: at 10^5
    /// nodes the copies were 106 bytes per node), and its rest length.
    orig: Vec<u32>,
}

impl EdgeList {
    /// Room for `m` edges in all: kept where there is, else made with `m / 16` to spare.
    fn make_room(&mut self, m: usize) {
        fn room<T>(v: &mut Vec<T>, m: usize) {
            if v.capacity() < m {
                v.reserve_exact(m + m / 16 - v.len());
            }
        }
        room(&mut self.flag, m);
        room(&mut self.orig, m);
    }

    #[inline(always)]
    fn push(&mut self, flag: u8, orig: usize) {
        if self.orig.len() == self.orig.capacity() {
            self.make_room(self.orig.len() + 1);
        }
        self.flag.push(flag);
        self.orig.push(orig as u32);
    }

    /// The spring constant of edge `e`.
    #[inline(always)]
    fn k_at(&self, e: usize) -> f64 {
        self.k[(self.flag[e] & 3) as usize]
    }

    fn len(&self) -> usize {
        self.orig.len()
    }
}

/// The springs of one connectivity, validated and sorted by kind of edge; see the module doc.
#[derive(Clone, Debug)]
pub struct SpringPlan {
    n: usize,
    edges: usize,
    params: SpringParams,
    cells: EdgeList,
    ghosts: EdgeList,
    /// Scratch of [`SpringPlan::remake`]: the nodes' kinds, decoded.
    kinds: Vec<NodeKind>,
}

impl SpringPlan {
    /// Records the heap arrays (see [`crate::memory`]).
    pub(crate) fn heap(&self, p: &mut crate::memory::HeapParts) {
        p.vec("cells.flag", &self.cells.flag);
        p.vec("cells.orig", &self.cells.orig);
        p.vec("ghosts.flag", &self.ghosts.flag);
        p.vec("ghosts.orig", &self.ghosts.orig);
        p.vec("kinds", &self.kinds);
    }

    /// Validates and splits `edges` between `n = kinds.len()` nodes. Errors: as the validation of
    /// [`super::spring::spring_forces`] (parameters, kinds, node indices; `rest` is checked at evaluation).
    pub fn new<K: KindCode>(
        kinds: &[K],
        edges: &[PeriodicEdge],
        params: &SpringParams,
    ) -> Result<SpringPlan, ForceError> {
        let mut plan = SpringPlan {
            n: 0,
            edges: 0,
            params: *params,
            cells: EdgeList::default(),
            ghosts: EdgeList::default(),
            kinds: Vec::new(),
        };
        plan.remake(kinds, edges, params)?;
        Ok(plan)
    }

    /// Makes the plan anew for `kinds`, `edges` and `params`, as [`SpringPlan::new`] does, in the
    /// plan's own buffers (no allocation once they are large enough: the connectivity's edges change
    /// every few steps of a moving tissue). On error the plan is left empty (no edges, no nodes).
    pub fn remake<K: KindCode>(
        &mut self,
        kinds: &[K],
        edges: &[PeriodicEdge],
        params: &SpringParams,
    ) -> Result<(), ForceError> {
        self.clear();
        params.validate()?;
        let n = kinds.len();
        // Each node's kind decoded once, so that the edge loop reads one byte per end.
        self.kinds.clear();
        self.kinds.reserve(n);
        for (node, k) in kinds.iter().enumerate() {
            match NodeKind::from_code(k.code()) {
                Some(kind) => self.kinds.push(kind),
                None => {
                    self.kinds.clear();
                    return Err(ForceError::InvalidKind {
                        node,
                        code: k.code(),
                    });
                }
            }
        }
        if edges.len() > u32::MAX as usize {
            return Err(ForceError::LengthMismatch {
                what: "edges",
                expected: u32::MAX as usize,
                found: edges.len(),
            });
        }
        let kinds = std::mem::take(&mut self.kinds);
        // Room for each list's edges, so that pushes rarely reallocate: when the lists together have
        // less room than there are edges (the first plan), each list's edges are counted and room made
        // for them with 1/16 to spare; a list that runs out later grows by 1/16 (`EdgeList::push`).
        // Room for every edge in both lists was, at 10^5 nodes, 180 of the plan's 356 bytes per node.
        if self.cells.orig.capacity() + self.ghosts.orig.capacity() < edges.len() {
            let cell = |i: u32| kinds.get(i as usize).is_some_and(|k| k.is_cell());
            let cell_cell = edges.iter().filter(|e| cell(e.i) & cell(e.j)).count();
            self.cells.make_room(cell_cell);
            self.ghosts.make_room(edges.len() - cell_cell);
        }
        // The products as the reference computes them per edge (`k * adhesion`), once.
        self.cells.k = [params.k * params.p_diff, params.k * params.p_same, 0.0, 0.0];
        self.ghosts.k = [0.0, params.k_ghost, params.k_ghost, params.k_ghost];
        let mut bad = None;
        for (e, edge) in edges.iter().enumerate() {
            let (i, j) = (edge.i as usize, edge.j as usize);
            let (ki, kj) = match (kinds.get(i), kinds.get(j)) {
                (Some(&ki), Some(&kj)) => (ki, kj),
                _ => {
                    bad = Some((e, if i >= n { i } else { j }));
                    break;
                }
            };
            if ki.is_cell() && kj.is_cell() {
                self.cells.push(u8::from(ki == kj), e);
            } else {
                let act = u8::from(!ki.is_cell()) | (u8::from(!kj.is_cell()) << 1);
                self.ghosts.push(act, e);
            }
        }
        self.kinds = kinds;
        if let Some((item, node)) = bad {
            self.clear();
            return Err(ForceError::NodeOutOfRange { item, node });
        }
        self.n = n;
        self.edges = edges.len();
        self.params = *params;
        Ok(())
    }

    /// No nodes, no edges; the buffers are kept.
    fn clear(&mut self) {
        self.n = 0;
        self.edges = 0;
        for l in [&mut self.cells, &mut self.ghosts] {
            l.flag.clear();
            l.orig.clear();
        }
    }

    /// The number of nodes the plan was made for.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the plan has no nodes.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The parameters the plan was made with.
    pub fn params(&self) -> &SpringParams {
        &self.params
    }

    /// The number of cell-cell edges and of edges with a ghost end.
    pub fn counts(&self) -> (usize, usize) {
        (self.cells.len(), self.ghosts.len())
    }

    fn check(
        &self,
        r: &[Vec3],
        edges: &[PeriodicEdge],
        rest: RestLengths,
    ) -> Result<(), ForceError> {
        check_len("positions", r.len(), self.n)?;
        check_len("edges", edges.len(), self.edges)?;
        if let RestLengths::PerEdge(s) = rest {
            check_len("rest", s.len(), self.edges)?;
        }
        Ok(())
    }

    /// Adds the spring forces into `forces` and returns `U_s`: exactly
    /// [`super::spring::spring_forces`] on the plan's kinds, `edges` and parameters. `edges` must be the
    /// list the plan was made from (the plan keeps each edge's index, not its nodes and shift); with
    /// another list of the same length the forces are those of its edges taken as of the kinds of the
    /// original's (an edge naming a node beyond the positions is an error). No allocation.
    pub fn forces(
        &self,
        r: &[Vec3],
        bx: &PeriodicBox,
        edges: &[PeriodicEdge],
        rest: RestLengths,
        forces: &mut [Vec3],
    ) -> Result<f64, ForceError> {
        self.check(r, edges, rest)?;
        check_len("forces", forces.len(), self.n)?;
        let cutoff = self.params.cutoff;
        let energy = evaluate::<false>(&self.cells, edges, r, bx, rest, cutoff, forces);
        let ghosts = evaluate::<true>(&self.ghosts, edges, r, bx, rest, cutoff, forces);
        match (energy, ghosts) {
            (Some(u), Some(_)) => Ok(u),
            // The reference reports the first offending edge in the original order, which may lie in
            // the other list: find it (errors only).
            _ => Err(self.first_error(edges, r, bx)),
        }
    }

    /// The error of the first edge, in the original order, whose length is zero or not finite (or
    /// that names a node beyond the positions).
    fn first_error(&self, edges: &[PeriodicEdge], r: &[Vec3], bx: &PeriodicBox) -> ForceError {
        let mut first: Option<(u32, ForceError)> = None;
        for list in [&self.cells, &self.ghosts] {
            for e in 0..list.len() {
                let edge = list.orig[e] as usize;
                let ed = edges[edge];
                let beyond = [ed.i, ed.j].into_iter().find(|&x| x as usize >= r.len());
                let d = edge_vector(&ed, r, bx);
                let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let err = if let Some(node) = beyond {
                    ForceError::NodeOutOfRange {
                        item: edge,
                        node: node as usize,
                    }
                } else if !len.is_finite() {
                    ForceError::NonFiniteEdge { edge }
                } else if len == 0.0 {
                    ForceError::ZeroLengthEdge { edge }
                } else {
                    continue;
                };
                if first.map_or(true, |(o, _)| list.orig[e] < o) {
                    first = Some((list.orig[e], err));
                }
                break;
            }
        }
        // Only called when an offending edge was seen.
        first.map_or(ForceError::NonFiniteEdge { edge: 0 }, |(_, e)| e)
    }
}

/// `r_in = image(r_j, shift) - r_i` of edge `ed`, as [`PeriodicBox::image`] and `sub` compute it; not
/// a number when a node is beyond the positions (the edge is then an error).
#[inline(always)]
fn edge_vector(ed: &PeriodicEdge, r: &[Vec3], bx: &PeriodicBox) -> Vec3 {
    let (i, j) = (ed.i as usize, ed.j as usize);
    if i >= r.len() || j >= r.len() {
        return [f64::NAN; 3];
    }
    let (ri, rj, sh) = (r[i], r[j], ed.shift);
    [
        (rj[0] + sh[0] as f64 * bx.lx) - ri[0],
        (rj[1] + sh[1] as f64 * bx.ly) - ri[1],
        rj[2] - ri[2],
    ]
}

/// Edges measured side by side: four independent square roots and divisions in flight, one check of
/// their lengths.
const LANES: usize = 4;

/// `|d|^2`, as `dot(d, d)` computes it.
#[inline(always)]
fn norm2(d: Vec3) -> f64 {
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

/// Whether `|d|^2` belongs to an edge of finite, non-zero length (else the edge is an error, whether or
/// not it is beyond the cutoff, as in the reference).
#[inline(always)]
fn measurable(l2: f64) -> bool {
    (l2 > 0.0) & (l2 < f64::INFINITY)
}

/// The energy sum of an evaluation.
struct Accumulator {
    energy: f64,
}

impl Accumulator {
    /// Adds edge `e`'s term `+f d` to end `i` and `-f d` to end `j` (ghost list: each only if it acts)
    /// and, for a cell-cell edge, `u` to the energy; nothing if the edge is not shorter than the cutoff.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn add<const GHOSTS: bool>(
        &mut self,
        list: &EdgeList,
        e: usize,
        ed: &PeriodicEdge,
        d: Vec3,
        len: f64,
        f: f64,
        u: f64,
        cutoff: f64,
        forces: &mut [Vec3],
    ) {
        let i = ed.i as usize;
        if len >= cutoff {
            return;
        }
        let (act_i, act_j) = if GHOSTS {
            let a = list.flag[e];
            (a & 1 != 0, a & 2 != 0)
        } else {
            self.energy += u;
            (true, true)
        };
        let fd = [f * d[0], f * d[1], f * d[2]];
        if act_i {
            let fi = &mut forces[i];
            fi[0] += fd[0];
            fi[1] += fd[1];
            fi[2] += fd[2];
        }
        if act_j {
            let j = ed.j as usize;
            let fj = &mut forces[j];
            fj[0] -= fd[0];
            fj[1] -= fd[1];
            fj[2] -= fd[2];
        }
    }
}

/// The rest length of edge `e` of the list (`1` on the ghost list).
#[inline(always)]
fn rest_at<const GHOSTS: bool>(rest: RestLengths, list: &EdgeList, e: usize) -> f64 {
    if GHOSTS {
        return 1.0;
    }
    match rest {
        RestLengths::Uniform(s) => s,
        RestLengths::PerEdge(s) => s[list.orig[e] as usize],
    }
}

/// Adds the forces of the edges of `list` (the cell-cell list, or with `GHOSTS` the list with a ghost
/// end) and returns the energy of the cell-cell edges, or `None` at the first edge of zero or non-finite
/// length (`forces` then holds a partial sum). Edges are measured [`LANES`] at a time, their terms added
/// one by one in the list's order.
#[inline(always)]
fn evaluate<const GHOSTS: bool>(
    list: &EdgeList,
    edges: &[PeriodicEdge],
    r: &[Vec3],
    bx: &PeriodicBox,
    rest: RestLengths,
    cutoff: f64,
    forces: &mut [Vec3],
) -> Option<f64> {
    let m = list.len();
    let mut a = Accumulator { energy: 0.0 };
    let mut e = 0;
    let mut ok = true;
    while e + LANES <= m {
        let ed: [PeriodicEdge; LANES] = std::array::from_fn(|q| edges[list.orig[e + q] as usize]);
        let d: [Vec3; LANES] = std::array::from_fn(|q| edge_vector(&ed[q], r, bx));
        let mut l2 = [0.0; LANES];
        let mut good = true;
        for q in 0..LANES {
            l2[q] = norm2(d[q]);
            good &= measurable(l2[q]);
        }
        if !good {
            ok = false;
            break;
        }
        let s: [f64; LANES] = std::array::from_fn(|q| rest_at::<GHOSTS>(rest, list, e + q));
        let k: [f64; LANES] = std::array::from_fn(|q| list.k_at(e + q));
        let (mut len, mut f, mut u) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
        for q in 0..LANES {
            len[q] = l2[q].sqrt();
            let st = len[q] - s[q];
            f[q] = k[q] * st / len[q];
            u[q] = 0.5 * k[q] * st * st;
        }
        for q in 0..LANES {
            a.add::<GHOSTS>(
                list,
                e + q,
                &ed[q],
                d[q],
                len[q],
                f[q],
                u[q],
                cutoff,
                forces,
            );
        }
        e += LANES;
    }
    while ok && e < m {
        let ed = edges[list.orig[e] as usize];
        let d = edge_vector(&ed, r, bx);
        let l2 = norm2(d);
        if measurable(l2) {
            let (s, k) = (rest_at::<GHOSTS>(rest, list, e), list.k_at(e));
            let len = l2.sqrt();
            let st = len - s;
            let (f, u) = (k * st / len, 0.5 * k * st * st);
            a.add::<GHOSTS>(list, e, &ed, d, len, f, u, cutoff, forces);
            e += 1;
        } else {
            ok = false;
        }
    }
    ok.then_some(a.energy)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::forces::spring::spring_forces;
    use crate::forces::test_support::{lattice_3d, perturb, System};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Parameters other than the defaults.
    const OTHER: SpringParams = SpringParams {
        k: 7.0,
        p_same: 0.8,
        p_diff: 0.3,
        cutoff: 1.3,
        k_ghost: 2.5,
    };

    fn bits(f: &[Vec3]) -> Vec<[u64; 3]> {
        f.iter().map(|v| v.map(f64::to_bits)).collect()
    }

    /// The plan and the reference on the same input, from the same starting buffer: identical bits.
    fn assert_same(s: &System, rest: &[f64], p: &SpringParams, start: &[Vec3]) {
        let mut want = start.to_vec();
        let u_want = spring_forces(&s.r, &s.bx, &s.kinds, &s.edges, rest, p, &mut want).unwrap();
        let plan = SpringPlan::new(&s.kinds, &s.edges, p).unwrap();
        let mut got = start.to_vec();
        let u = plan
            .forces(&s.r, &s.bx, &s.edges, RestLengths::PerEdge(rest), &mut got)
            .unwrap();
        assert_eq!(u.to_bits(), u_want.to_bits());
        assert_eq!(bits(&got), bits(&want));
        if let Some(&s0) = rest.first() {
            if rest.iter().all(|&x| x == s0) {
                let mut uni = start.to_vec();
                let u = plan
                    .forces(&s.r, &s.bx, &s.edges, RestLengths::Uniform(s0), &mut uni)
                    .unwrap();
                assert_eq!(u.to_bits(), u_want.to_bits());
                assert_eq!(bits(&uni), bits(&want));
            }
        }
    }

    #[test]
    fn bitwise_the_reference_with_ghosts_cutoff_and_rest_lengths() {
        let mut beyond_seen = 0;
        for seed in 0..6 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut s = lattice_3d(6 + seed as usize % 3, 6, 3, 1);
            // Large enough a perturbation that some edges are beyond the cutoff.
            perturb(&mut s, &mut rng, 0.35);
            let p = SpringParams::default();
            let (cells, ghosts) = SpringPlan::new(&s.kinds, &s.edges, &p).unwrap().counts();
            assert!(cells > 0 && ghosts > 0 && cells + ghosts == s.edges.len());
            beyond_seen += s
                .edges
                .iter()
                .filter(|e| {
                    let d = crate::geometry::sub(
                        s.bx.image(s.r[e.j as usize], e.shift),
                        s.r[e.i as usize],
                    );
                    crate::geometry::norm(d) >= p.cutoff
                })
                .count();
            let n = s.r.len();
            let random: Vec<f64> = s.edges.iter().map(|_| rng.random_range(0.0..1.1)).collect();
            let start: Vec<Vec3> = (0..n)
                .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
                .collect();
            assert_same(&s, &random, &p, &vec![[0.0; 3]; n]);
            assert_same(&s, &random, &p, &start);
            assert_same(&s, &vec![1.0; s.edges.len()], &p, &vec![[0.0; 3]; n]);
            // Other parameters, and i32 kinds.
            let q = OTHER;
            assert_same(&s, &random, &q, &start);
        }
        assert!(beyond_seen > 0, "the cutoff was never exercised");
    }

    /// A plan made again in another plan's buffers (`remake`, what the model does when its
    /// connectivity changes) is the plan `new` makes: the same counts and the same forces, bit for bit;
    /// a refused remake leaves an empty plan that can be remade.
    #[test]
    fn a_remade_plan_is_a_new_plan() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let p = SpringParams::default();
        let q = OTHER;
        let mut plan = SpringPlan::new(&[2u8], &[], &p).unwrap();
        for (k, (nx, params)) in [(8, p), (6, q), (7, p), (6, p)].into_iter().enumerate() {
            let mut s = lattice_3d(nx, 6, 3, 1);
            perturb(&mut s, &mut rng, 0.3);
            plan.remake(&s.kinds, &s.edges, &params).unwrap();
            let fresh = SpringPlan::new(&s.kinds, &s.edges, &params).unwrap();
            assert_eq!(plan.counts(), fresh.counts(), "system {k}");
            assert_eq!((plan.len(), *plan.params()), (fresh.len(), params));
            let rest: Vec<f64> = s.edges.iter().map(|_| rng.random_range(0.5..1.1)).collect();
            let (mut a, mut b) = (vec![[0.0; 3]; s.r.len()], vec![[0.0; 3]; s.r.len()]);
            let ua = plan
                .forces(&s.r, &s.bx, &s.edges, RestLengths::PerEdge(&rest), &mut a)
                .unwrap();
            let ub = fresh
                .forces(&s.r, &s.bx, &s.edges, RestLengths::PerEdge(&rest), &mut b)
                .unwrap();
            assert_eq!(
                (ua.to_bits(), bits(&a)),
                (ub.to_bits(), bits(&b)),
                "system {k}"
            );
        }
        let bad = [PeriodicEdge {
            i: 0,
            j: 2,
            shift: [0, 0],
        }];
        assert_eq!(
            plan.remake(&[2u8, 2], &bad, &p).unwrap_err(),
            ForceError::NodeOutOfRange { item: 0, node: 2 }
        );
        assert_eq!((plan.len(), plan.counts()), (0, (0, 0)));
        assert!(plan.remake(&[2u8, 9], &[], &p).is_err());
        assert_eq!((plan.len(), plan.counts()), (0, (0, 0)));
        let s = lattice_3d(6, 6, 3, 1);
        plan.remake(&s.kinds, &s.edges, &p).unwrap();
        assert_eq!(
            plan.counts(),
            SpringPlan::new(&s.kinds, &s.edges, &p).unwrap().counts()
        );
    }

    /// The room each list keeps (its edges' arrays): at most its edges and 1/16 over the most it
    /// has held, not every edge in both lists; and remaking a plan of no more edges allocates nothing.
    #[test]
    fn a_plan_keeps_room_for_its_own_edges_only() {
        fn room(l: &EdgeList) -> [usize; 2] {
            [l.flag.capacity(), l.orig.capacity()]
        }
        let p = SpringParams::default();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut s = lattice_3d(8, 6, 3, 1);
        perturb(&mut s, &mut rng, 0.3);
        let mut plan = SpringPlan::new(&s.kinds, &s.edges, &p).unwrap();
        let (nc, ng) = plan.counts();
        assert!(nc > 0 && ng > 0 && nc + ng == s.edges.len());
        for (l, m) in [(&plan.cells, nc), (&plan.ghosts, ng)] {
            let r = room(l);
            assert!(
                r.iter().all(|&c| c >= m && c <= m + m / 16),
                "{r:?} for {m}"
            );
        }
        // Fewer edges (a smaller lattice): the same buffers.
        let before = (room(&plan.cells), room(&plan.ghosts));
        let small = lattice_3d(6, 6, 3, 1);
        plan.remake(&small.kinds, &small.edges, &p).unwrap();
        assert_eq!((room(&plan.cells), room(&plan.ghosts)), before);
        // More edges than the room: each list grows by about 1/16 at a time, not doubled.
        let mut big = lattice_3d(12, 8, 3, 1);
        perturb(&mut big, &mut rng, 0.3);
        plan.remake(&big.kinds, &big.edges, &p).unwrap();
        let (bc, bg) = plan.counts();
        for (l, m) in [(&plan.cells, bc), (&plan.ghosts, bg)] {
            let c = room(l)[0];
            assert!(c >= m && c <= m + m / 16 + 1, "room {c} for {m} edges");
        }
    }

    #[test]
    fn a_node_joined_to_its_own_image_and_an_unsorted_list() {
        // A box one cell wide: node 0 is joined to its own image. Edges deliberately out of order.
        let bx = PeriodicBox::new(1.2, 5.0);
        let r = vec![[0.1, 0.2, 0.0], [0.6, 1.0, 0.3], [0.3, 0.9, 1.1]];
        let e = |i, j, shift| PeriodicEdge { i, j, shift };
        let edges = vec![
            e(1, 2, [0, 0]),
            e(0, 0, [1, 0]),
            e(0, 1, [0, 0]),
            e(0, 2, [-1, 0]),
        ];
        let rest = [0.9, 0.8, 1.0, 0.7];
        for kinds in [[2u8, 2, 1], [0, 2, 0], [0, 0, 0]] {
            let s = System {
                r: r.clone(),
                kinds: kinds.to_vec(),
                bx,
                edges: edges.clone(),
                tris: vec![],
            };
            assert_same(&s, &rest, &SpringParams::default(), &[[0.5; 3]; 3]);
        }
    }

    #[test]
    fn the_same_errors_as_the_reference() {
        let p = SpringParams::default();
        let bx = PeriodicBox::new(10.0, 10.0);
        // Nodes 0 and 1 coincide (a zero-length edge), node 3 is NaN (a non-finite edge); 2 is a ghost.
        let r = vec![[1.0; 3], [1.0; 3], [2.0, 1.0, 1.0], [f64::NAN, 1.0, 1.0]];
        let kinds = [2u8, 2, 0, 2];
        let e = |i, j| PeriodicEdge {
            i,
            j,
            shift: [0, 0],
        };
        // The first offending edge in the edges' order is reported, whichever list it falls in.
        for edges in [
            vec![e(0, 2), e(0, 1), e(2, 3)], // cell-cell zero first, then the ghost edge to NaN
            vec![e(0, 2), e(2, 3), e(0, 1)], // the ghost edge to NaN first
            vec![e(0, 2), e(1, 3), e(0, 1)], // a cell-cell NaN edge, then a zero one
        ] {
            let rest = vec![1.0; edges.len()];
            let mut f = vec![[0.0; 3]; 4];
            let want = spring_forces(&r, &bx, &kinds, &edges, &rest, &p, &mut f);
            assert!(want.is_err());
            let plan = SpringPlan::new(&kinds, &edges, &p).unwrap();
            let mut g = vec![[0.0; 3]; 4];
            let got = plan.forces(&r, &bx, &edges, RestLengths::Uniform(1.0), &mut g);
            assert_eq!(got, want, "{edges:?}");
            assert!(g.iter().flatten().all(|x| !x.is_nan()));
        }
        let s = lattice_3d(6, 6, 3, 1);
        let plan = SpringPlan::new(&s.kinds, &s.edges, &p).unwrap();
        let mut f = vec![[0.0; 3]; s.r.len()];
        // Validation at construction and lengths at evaluation.
        assert_eq!(
            SpringPlan::new(&[2u8, 5], &[], &p).unwrap_err(),
            ForceError::InvalidKind { node: 1, code: 5 }
        );
        let bad = [PeriodicEdge {
            i: 0,
            j: 2,
            shift: [0, 0],
        }];
        assert_eq!(
            SpringPlan::new(&[2u8, 2], &bad, &p).unwrap_err(),
            ForceError::NodeOutOfRange { item: 0, node: 2 }
        );
        assert!(SpringPlan::new(&[2u8], &[], &SpringParams { k: -1.0, ..p }).is_err());
        assert!(matches!(
            plan.forces(&s.r, &s.bx, &s.edges, RestLengths::PerEdge(&[1.0]), &mut f),
            Err(ForceError::LengthMismatch { what: "rest", .. })
        ));
        assert!(matches!(
            plan.forces(
                &s.r[1..],
                &s.bx,
                &s.edges,
                RestLengths::Uniform(1.0),
                &mut f
            ),
            Err(ForceError::LengthMismatch { .. })
        ));
        // The plan reads its edges' nodes from the list given: one of another length is refused,
        // one naming a node beyond the positions is an error (not a panic), the forces untouched
        // but for a partial sum.
        assert!(matches!(
            plan.forces(
                &s.r,
                &s.bx,
                &s.edges[1..],
                RestLengths::Uniform(1.0),
                &mut f
            ),
            Err(ForceError::LengthMismatch { what: "edges", .. })
        ));
        let mut beyond = s.edges.clone();
        let last = beyond.len() - 1;
        beyond[last].j = s.r.len() as u32 + 7;
        assert_eq!(
            plan.forces(&s.r, &s.bx, &beyond, RestLengths::Uniform(1.0), &mut f),
            Err(ForceError::NodeOutOfRange {
                item: last,
                node: s.r.len() + 7
            })
        );
    }
}
