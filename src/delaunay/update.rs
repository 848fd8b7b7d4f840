//! Keeping the triangulation across a time step: check it against the moved points, exactly, and
//! rebuild only when it is no longer Delaunay.
//!
//! The engine wraps positions into the box after each step, so a node that crossed a boundary comes
//! back with its stored position moved by a whole period. Its images are then renamed: the image
//! `(i, o)` of the old positions is the image `(i, o + w_i)` of the new ones, with `w_i` the periods
//! it was wrapped by, `w_i = round((old_i - new_i) / L)` in x and y (a node moves far less than half a
//! box in one step). The connectivity is kept when, for the renamed tetrahedra on the new positions,
//! - every tetrahedron is positively oriented (exact) and their volumes still sum to the torus
//!   volume (so the complex still covers the 3-torus once), and
//! - every face is locally Delaunay: the vertex across it is outside the circumsphere, in the
//!   perturbed sense (exact; no tie between two images of one node),
//!
//! because a triangulation all of whose faces are locally Delaunay is Delaunay (Delaunay's lemma,
//! which holds for the perturbed predicate too, as it defines a generic lifting). Otherwise the
//! faces that fail are repaired by Lawson flips (2-3 and 3-2; a face that needs a 4-4 flip, or whose
//! flip would touch a tetrahedron twice in a tiny box, is left), and the result is checked again,
//! face by face. A tetrahedron that would invert (flips cannot undo that) sends the update to the
//! midpoint of the move first, recursively (a sliver flattening on the way stops being Delaunay
//! before it inverts, so the flips there remove it). If a face still fails, or the subdivision runs
//! out, the triangulation is rebuilt from scratch at the target positions.
//! The z period stays fixed while the connectivity is kept; when the points' z range leaves less than
//! half the gap, the triangulation is rebuilt with a new z period.

use super::build::{edge_list, normalise, volume, volume_matches};
use super::predicates::{moved_image, narrow_offset, Frame, Image};
use super::{DelaunayError, Edge, Offset, Options, PeriodicDelaunay, FACE};
use crate::geometry::Vec3;

/// Depth and total number of the midpoint subdivisions of one `update` (see `advance`).
const MAX_DEPTH: u32 = 5;
const MAX_SUBSTEPS: u32 = 16;

/// Why `update` rebuilt the triangulation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RebuildReason {
    /// A tetrahedron became flat or inverted (or the complex no longer covers the torus once).
    Inverted,
    /// A face is no longer locally Delaunay.
    NotDelaunay,
    /// A tie between two images of one node decided a face: rebuilt so that `build` can judge it.
    TieBetweenImages,
    /// The points' z range left less than half the gap in the fixed z period.
    GapClosing,
    /// The flip repair found the complex inconsistent (a bug if it ever happens).
    FlipFailed,
    /// An image offset, followed through the nodes' wraps, no longer fits a byte ([`Image`]): the
    /// nodes wrapped around the box about a hundred times since the build.
    FarOffset,
}

/// What `update` did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UpdateOutcome {
    /// Every face still locally Delaunay: the connectivity is kept (offsets follow the wraps).
    Kept,
    /// Repaired by `flips` 2-3 / 3-2 flips (Lawson), then verified locally Delaunay everywhere.
    Repaired { flips: usize },
    /// Rebuilt from scratch.
    Rebuilt(RebuildReason),
}

impl PeriodicDelaunay {
    /// Brings the triangulation up to date with moved (and wrapped) positions: keeps the
    /// connectivity if it is still Delaunay, else rebuilds. On error nothing changes.
    pub fn update(&mut self, points: &[Vec3]) -> Result<UpdateOutcome, DelaunayError> {
        let n = self.n;
        if points.len() != n {
            return Err(DelaunayError::WrongCount {
                expected: n,
                got: points.len(),
            });
        }
        let pbox = self.periodic_box();
        for (index, p) in points.iter().enumerate() {
            if !p.iter().all(|c| c.is_finite()) {
                return Err(DelaunayError::NonFinite { index, point: *p });
            }
            if !p.iter().all(|&c| super::build::in_range(c)) {
                return Err(DelaunayError::OutOfRange { index, point: *p });
            }
            if !pbox.contains(*p) {
                return Err(DelaunayError::OutsideBox {
                    index,
                    point: *p,
                    lx: self.lx,
                    ly: self.ly,
                });
            }
        }
        let mut budget = MAX_SUBSTEPS;
        let mut backup = None;
        match self.advance(points, 0, &mut budget, &mut backup) {
            Ok(0) => Ok(UpdateOutcome::Kept),
            Ok(flips) => Ok(UpdateOutcome::Repaired { flips }),
            Err(reason) => {
                match PeriodicDelaunay::build_with(points, pbox, &self.rebuild_options()) {
                    Ok(t) => {
                        *self = t;
                        Ok(UpdateOutcome::Rebuilt(reason))
                    }
                    Err(e) => {
                        // An intermediate step may have committed: a failed call changes nothing.
                        if let Some(b) = backup {
                            *self = b;
                        }
                        Err(e)
                    }
                }
            }
        }
    }

    /// `try_keep` towards `target`; when a tetrahedron would invert, first to the midpoint of the
    /// move (a sliver that flattens on the way is, just before, no longer Delaunay, so flips at an
    /// intermediate position remove it before it inverts), recursively. Each successful step
    /// commits, so on failure the caller rebuilds from whatever was reached.
    fn advance(
        &mut self,
        target: &[Vec3],
        depth: u32,
        budget: &mut u32,
        backup: &mut Option<PeriodicDelaunay>,
    ) -> Result<usize, RebuildReason> {
        if *budget == 0 {
            return Err(RebuildReason::Inverted);
        }
        *budget -= 1;
        match self.try_keep(target) {
            Err(RebuildReason::Inverted) if depth < MAX_DEPTH => {
                if backup.is_none() {
                    *backup = Some(self.clone());
                }
                let pbox = self.periodic_box();
                let mid: Vec<Vec3> = self
                    .positions
                    .iter()
                    .zip(target)
                    .map(|(a, b)| {
                        let d = pbox.min_image(*a, *b);
                        pbox.wrap([a[0] + 0.5 * d[0], a[1] + 0.5 * d[1], a[2] + 0.5 * d[2]])
                            .0
                    })
                    .collect();
                let first = self.advance(&mid, depth + 1, budget, backup)?;
                let second = self.advance(target, depth + 1, budget, backup)?;
                Ok(first + second)
            }
            r => r,
        }
    }

    /// The exact checks of the module comment, with Lawson flips for the faces that fail; commits
    /// the renamed (and repaired) connectivity if they all pass at the end. Returns the flip count.
    fn try_keep(&mut self, points: &[Vec3]) -> Result<usize, RebuildReason> {
        let zmin = points.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
        let zmax = points
            .iter()
            .map(|p| p[2])
            .fold(f64::NEG_INFINITY, f64::max);
        if self.lz - (zmax - zmin) < 0.5 * self.gap {
            return Err(RebuildReason::GapClosing);
        }
        let len = [self.lx, self.ly];
        let wraps: Vec<[i32; 2]> = self
            .positions
            .iter()
            .zip(points)
            .map(|(old, new)| [0, 1].map(|k| ((old[k] - new[k]) / len[k]).round() as i32))
            .collect();
        // (Old and new points are both in the box, so each wrap is -1, 0 or 1: the renamed offsets
        // and the adjacency shifts made from them stay far within a byte.)
        let rename = |im: Image| moved_image(im, wraps[im.0 as usize]);
        // The renaming adds the same w_j to an image whichever frame names it, so the adjacency
        // shifts are unchanged.
        let tets: Vec<[Image; 4]> = self
            .tets
            .iter()
            .map(|v| Some([rename(v[0])?, rename(v[1])?, rename(v[2])?, rename(v[3])?]))
            .collect::<Option<_>>()
            .ok_or(RebuildReason::FarOffset)?;
        let f = self.frame(points.to_vec());
        let mut mesh = Mesh {
            corrupt: false,
            far: std::cell::Cell::new(false),
            f: &f,
            ws: None,
            alive: vec![true; tets.len()],
            tets: super::adjacency::Quads::from_rows(tets),
            adj: self.adjacent.clone(),
            free: Vec::new(),
            undo: None,
        };
        for v in &mesh.tets {
            if mesh.orient(v) <= 0 {
                return Err(RebuildReason::Inverted);
            }
        }
        let vol: f64 = mesh.tets.rows().map(|v| volume(&f, v)).sum();
        let want = self.lx * self.ly * self.lz;
        if !volume_matches(vol, want) {
            return Err(RebuildReason::Inverted);
        }
        let mut queue: Vec<(u32, u8)> = Vec::new();
        // Each face once: the local Delaunay test of a face is the same from both of its tetrahedra
        // (the perturbed predicate is that of a generic lifting), so the side with the smaller index
        // decides, and a violation found there is repaired there.
        for t in 0..mesh.tets.len() {
            for k in 0..4 {
                if (mesh.adj.tet(t, k) as usize) < t {
                    continue;
                }
                if mesh.violates(t as u32, k)? {
                    queue.push((t as u32, k as u8));
                }
            }
        }
        // Lawson's flips from the failing faces; the faces of every tetrahedron they made are verified,
        // and so are the failing faces no flip could remove (they fail the repair: rebuilt).
        let flips = super::repair::lawson(&mut mesh, &queue)?;
        let any_wrap = wraps.iter().any(|w| *w != [0, 0]);
        if flips == 0 {
            if any_wrap {
                self.rename_committed(&mesh.tets, &wraps);
            }
            self.positions = points.to_vec();
            return Ok(0);
        }
        // Every live tetrahedron links to live ones.
        for t in 0..mesh.tets.len() {
            if !mesh.alive[t] {
                continue;
            }
            for k in 0..4 {
                let u = mesh.adj.tet(t, k) as usize;
                if u >= mesh.alive.len() || !mesh.alive[u] {
                    return Err(RebuildReason::FlipFailed);
                }
            }
        }
        // Compact, normalise each frame, translate the shifts accordingly.
        let mut index = vec![u32::MAX; mesh.tets.len()];
        let mut tets = Vec::with_capacity(mesh.tets.len());
        let mut moved: Vec<Offset> = Vec::with_capacity(mesh.tets.len());
        for (t, v) in mesh.tets.rows().enumerate() {
            if mesh.alive[t] {
                index[t] = tets.len() as u32;
                let (nv, a) = normalise(v);
                tets.push(nv);
                moved.push(a);
            }
        }
        let adjacent = super::adjacency::Adjacency::from_rows(
            mesh.adj
                .rows()
                .enumerate()
                .filter(|&(t, _)| mesh.alive[t])
                .map(|(t, a)| {
                    let at = moved[index[t] as usize];
                    a.map(|(u, s)| {
                        let au = moved[index[u as usize] as usize];
                        (index[u as usize], [0, 1, 2].map(|d| s[d] + at[d] - au[d]))
                    })
                }),
        );
        self.edges = edge_list(&tets);
        self.tets = super::adjacency::Quads::from_rows(tets);
        self.adjacent = adjacent;
        self.invalidate_neighbours();
        self.positions = points.to_vec();
        Ok(flips)
    }
}

impl PeriodicDelaunay {
    /// Commits renamed tetrahedra (same connectivity, nodes wrapped): normalises their frames and
    /// renames the edges in place (`s' = s + w_j - w_i`), without recomputing the edge set.
    fn rename_committed(&mut self, renamed: &super::adjacency::Quads, wraps: &[[i32; 2]]) {
        let mut moved: Vec<Offset> = Vec::with_capacity(renamed.len());
        for (t, v) in renamed.rows().enumerate() {
            let (nv, a) = normalise(v);
            self.tets.set_row(t, nv);
            moved.push(a);
        }
        for t in 0..self.adjacent.len() {
            let at = moved[t];
            for k in 0..4 {
                let (u, s) = self.adjacent.get(t, k);
                let au = moved[u as usize];
                self.adjacent
                    .set_shift(t, k, [0, 1, 2].map(|d| s[d] + at[d] - au[d]));
            }
        }
        let mut far = false;
        for e in self.edges.iter_mut() {
            let (wi, wj) = (wraps[e.i as usize], wraps[e.j as usize]);
            let o = e.shift.map(i32::from);
            match narrow_offset([o[0] + wj[0] - wi[0], o[1] + wj[1] - wi[1], o[2]]) {
                Some(s) => *e = Edge::between((e.i, [0, 0, 0]), (e.j, s)),
                None => far = true,
            }
        }
        if far {
            // (Not seen: the renamed tetrahedra's offsets fit, and an edge's shift is the difference
            // of two of them.) Made from the tetrahedra instead.
            self.edges = edge_list(&self.tets);
        }
        self.edges.sort_unstable();
        self.invalidate_neighbours();
    }
}

/// The triangulation being repaired: tetrahedra in the output orientation, each in its own frame.
pub(super) struct Mesh<'a> {
    pub(super) f: &'a Frame<'a>,
    /// When set, the image `(v, o)` of the tetrahedra is the point `f.base[v] + (o - ws[v]) . L` (x, y):
    /// the predicates read the frame through this renaming (see `repair.rs`).
    pub(super) ws: Option<&'a [[i32; 2]]>,
    pub(super) tets: super::adjacency::Quads,
    pub(super) adj: super::adjacency::Adjacency,
    pub(super) alive: Vec<bool>,
    pub(super) free: Vec<u32>,
    pub(super) corrupt: bool,
    /// Set when an image renamed through `ws` did not fit an [`Image`] (its predicates were then not
    /// those of the frame: the caller rolls the flips back).
    pub(super) far: std::cell::Cell<bool>,
    /// Undo log (when `Some`): the first saved state of every pre-existing slot a flip writes, and
    /// the slot count before the first flip.
    pub(super) undo: Option<Undo>,
}

/// A slot's saved state: index, tetrahedron, adjacency, alive.
pub(super) type Saved = (u32, [Image; 4], [(u32, Offset); 4], bool);

/// What `Mesh::rollback` needs to restore the mesh as it was before the flips.
pub(super) struct Undo {
    pub(super) len: usize,
    pub(super) saved: Vec<Saved>,
    pub(super) stamp: Vec<bool>,
}

#[inline]
fn shifted(v: [Image; 4], s: Offset) -> [Image; 4] {
    v.map(|(m, o)| (m, [o[0] + s[0], o[1] + s[1], o[2] + s[2]]))
}

#[inline]
fn plus_image(p: Image, s: Offset) -> Image {
    (p.0, plus(p.1, s))
}

#[inline]
fn minus(p: Image, s: Offset) -> Image {
    (p.0, [p.1[0] - s[0], p.1[1] - s[1], p.1[2] - s[2]])
}

#[inline]
fn plus(a: Offset, b: Offset) -> Offset {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

impl Mesh<'_> {
    /// An image of the tetrahedra as an image of the frame.
    #[inline]
    fn map(&self, im: Image) -> Image {
        match self.ws {
            None => im,
            Some(ws) => {
                let s = ws[im.0 as usize];
                match moved_image(im, [-s[0], -s[1]]) {
                    Some(im) => im,
                    None => {
                        self.far.set(true);
                        im
                    }
                }
            }
        }
    }

    /// Exact sign of the output orientation `det[b-a, c-a, d-a]`.
    #[inline]
    pub(super) fn orient(&self, v: [Image; 4]) -> i32 {
        let v = v.map(|x| self.map(x));
        self.f.orient3d([v[1], v[0], v[2], v[3]])
    }

    /// Saves slot `s` in the undo log the first time it is about to be written.
    #[inline]
    pub(super) fn save(&mut self, s: u32) {
        let Some(u) = self.undo.as_mut() else {
            return;
        };
        let i = s as usize;
        if i < u.len && !u.stamp[i] {
            u.stamp[i] = true;
            u.saved
                .push((s, self.tets.row(i), self.adj.row(i), self.alive[i]));
        }
    }

    /// Restores the mesh as it was when the undo log was opened.
    pub(super) fn rollback(&mut self) {
        if let Some(u) = self.undo.take() {
            for &(s, t, a, al) in u.saved.iter().rev() {
                self.tets.set_row(s as usize, t);
                self.adj.set_row(s as usize, a);
                self.alive[s as usize] = al;
            }
            self.tets.truncate(u.len);
            self.adj.truncate(u.len);
            self.alive.truncate(u.len);
        }
    }

    /// The neighbour across face `k` of `t`: (tetrahedron, shift into t's frame, its local index of
    /// the vertex opposite the face, that vertex in t's frame).
    fn across(&self, t: u32, k: usize) -> Option<(u32, Offset, usize, Image)> {
        let (u, s) = self.adj.get(t as usize, k);
        if u as usize >= self.tets.len() {
            return None;
        }
        let v = self.tets.row(t as usize);
        let w = shifted(self.tets.row(u as usize), s);
        let mut ku = None;
        for (m, x) in w.iter().enumerate() {
            if (0..4).all(|j| j == k || v[j] != *x) {
                if ku.is_some() {
                    return None;
                }
                ku = Some(m);
            }
        }
        ku.map(|m| (u, s, m, w[m]))
    }

    /// Whether face `k` of `t` is not locally Delaunay (perturbed, exact).
    pub(super) fn violates(&self, t: u32, k: usize) -> Result<bool, RebuildReason> {
        let Some((_, _, _, e)) = self.across(t, k) else {
            return Err(RebuildReason::Inverted);
        };
        let v = self.tets.row(t as usize).map(|x| self.map(x));
        let e = self.map(e);
        let q = [v[1], v[0], v[2], v[3], e];
        let exact = self.f.insphere(q);
        if exact != 0 {
            return Ok(exact > 0);
        }
        if (0..5).any(|i| (i + 1..5).any(|j| q[i].0 == q[j].0)) {
            return Err(RebuildReason::TieBetweenImages);
        }
        Ok(self.f.sos_tiebreak(q) > 0)
    }

    /// The local index in `x` of its face `face - sigma` (`face` in another tetrahedron's frame,
    /// `sigma` the shift of `x` into it): the vertex of `x` not on the face. `None` when all four are
    /// on it (an inconsistent complex).
    pub(super) fn face_entry(&self, x: u32, sigma: Offset, face: [Image; 3]) -> Option<usize> {
        let fx = face.map(|p| minus(p, sigma));
        (0..4).find(|&j| !fx.contains(&self.tets.get(x as usize, j)))
    }

    /// Points the neighbour `x` (in whose frame the new tetrahedron's face is `face - sigma`) back at
    /// the new tetrahedron `slot`.
    fn set_back(&mut self, x: u32, sigma: Offset, face: [Image; 3], slot: u32) {
        match self.face_entry(x, sigma, face) {
            Some(j) => {
                self.save(x);
                self.adj
                    .set(x as usize, j, (slot, [-sigma[0], -sigma[1], -sigma[2]]))
            }
            // Cannot happen for a consistent complex; the repair is then abandoned (rebuild).
            None => self.corrupt = true,
        }
    }

    /// A 2-3 or 3-2 flip removing face `k` of `t`, if one is possible; returns the new tetrahedra.
    pub(super) fn flip(&mut self, t: u32, k: usize) -> Option<Vec<u32>> {
        let (u, s, ku, e) = self.across(t, k)?;
        if u == t {
            return None;
        }
        let tt = self.tets.row(t as usize);
        let ms: Vec<usize> = (0..4).filter(|&m| m != k).collect();
        let cand: Vec<[Image; 4]> = ms
            .iter()
            .map(|&m| {
                let mut w = tt;
                w[m] = e;
                w
            })
            .collect();
        let o: Vec<i32> = cand.iter().map(|&w| self.orient(w)).collect();
        let at = self.adj.row(t as usize);
        let au = self.adj.row(u as usize);
        let uu = self.tets.row(u as usize);
        // Neighbour of u across its face opposite the vertex X of t (X in t's frame), in t's frame.
        let u_outer = |x: Image| -> Option<(u32, Offset)> {
            let j = uu.iter().position(|&y| y == minus(x, s))?;
            if j == ku {
                return None;
            }
            let (w, sigma) = au[j];
            Some((w, plus(sigma, s)))
        };
        if o.iter().all(|&x| x > 0) {
            // 2-3: the segment from t's apex to e crosses the face; three tetrahedra around d-e.
            let mut outer = Vec::new();
            for &m in &ms {
                outer.push((at[m], u_outer(tt[m])?));
            }
            if outer
                .iter()
                .any(|(a, b)| [t, u].contains(&a.0) || [t, u].contains(&b.0))
            {
                return None;
            }
            let slots = [t, u, self.alloc()];
            for &sl in &slots {
                self.save(sl);
            }
            for (i, &m) in ms.iter().enumerate() {
                let slot = slots[i];
                self.tets.set_row(slot as usize, cand[i]);
                self.alive[slot as usize] = true;
                let mut a = [(u32::MAX, [0i8; 3]); 4];
                a[m] = outer[i].0;
                a[k] = outer[i].1;
                for (j, &p) in ms.iter().enumerate() {
                    if p != m {
                        // The face opposite p is shared with the tetrahedron in which p became e.
                        a[p] = (slots[j], [0, 0, 0]);
                    }
                }
                self.adj.set_row(slot as usize, a);
            }
            for (i, &m) in ms.iter().enumerate() {
                let w = cand[i];
                let face_e = [0, 1, 2, 3].map(|j| w[j]);
                let f_m: Vec<Image> = (0..4).filter(|&j| j != m).map(|j| face_e[j]).collect();
                let f_k: Vec<Image> = (0..4).filter(|&j| j != k).map(|j| face_e[j]).collect();
                let (x1, s1) = outer[i].0;
                let (x2, s2) = outer[i].1;
                self.set_back(x1, s1, [f_m[0], f_m[1], f_m[2]], slots[i]);
                self.set_back(x2, s2, [f_k[0], f_k[1], f_k[2]], slots[i]);
            }
            return Some(slots.to_vec());
        }
        // 4-4: d, e and two face vertices exactly coplanar (the segment d-e meets their edge), the
        // other two sides positive.
        let zero: Vec<usize> = (0..3).filter(|&i| o[i] == 0).collect();
        if zero.len() == 1 && o.iter().filter(|&&x| x > 0).count() == 2 {
            return self.flip44(t, k, ms[zero[0]]);
        }
        // 3-2: e is beyond exactly one side face of t (opposite m0); the edge of the other two face
        // vertices has exactly three tetrahedra, t, u and v, when v holds e.
        let neg: Vec<usize> = (0..3).filter(|&i| o[i] < 0).collect();
        if neg.len() != 1 || o.iter().filter(|&&x| x > 0).count() != 2 {
            return None;
        }
        let i0 = neg[0];
        let m0 = ms[i0];
        let (v, sv) = at[m0];
        if v == t || v == u {
            return None;
        }
        let vv = shifted(self.tets.row(v as usize), sv);
        let mut extra = vv
            .iter()
            .filter(|x| !(0..4).any(|j| j != m0 && tt[j] == **x));
        if extra.next() != Some(&e) || extra.next().is_some() {
            return None;
        }
        let av = self.adj.row(v as usize);
        let v_orig = self.tets.row(v as usize);
        let v_outer = |x: Image| -> Option<(u32, Offset)> {
            let j = v_orig.iter().position(|&y| y == minus(x, sv))?;
            let (w, sigma) = av[j];
            Some((w, plus(sigma, sv)))
        };
        let keep: Vec<usize> = (0..3).filter(|&i| i != i0).collect();
        let mut outer = Vec::new();
        for &i in &keep {
            let m = ms[i];
            outer.push((at[m], u_outer(tt[m])?, v_outer(tt[m])?));
        }
        if outer
            .iter()
            .any(|(a, b, c)| [a.0, b.0, c.0].iter().any(|x| [t, u, v].contains(x)))
        {
            return None;
        }
        let slots = [t, u];
        self.save(t);
        self.save(u);
        self.save(v);
        for (n, &i) in keep.iter().enumerate() {
            let m = ms[i];
            let other = ms[keep[1 - n]];
            let slot = slots[n];
            self.tets.set_row(slot as usize, cand[i]);
            let mut a = [(u32::MAX, [0i8; 3]); 4];
            a[m] = outer[n].0;
            a[k] = outer[n].1;
            a[m0] = outer[n].2;
            a[other] = (slots[1 - n], [0, 0, 0]);
            self.adj.set_row(slot as usize, a);
        }
        for (n, &i) in keep.iter().enumerate() {
            let m = ms[i];
            let w = cand[i];
            let face = |skip: usize| -> [Image; 3] {
                let f: Vec<Image> = (0..4).filter(|&j| j != skip).map(|j| w[j]).collect();
                [f[0], f[1], f[2]]
            };
            let ((x1, s1), (x2, s2), (x3, s3)) = outer[n];
            self.set_back(x1, s1, face(m), slots[n]);
            self.set_back(x2, s2, face(k), slots[n]);
            self.set_back(x3, s3, face(m0), slots[n]);
        }
        self.alive[v as usize] = false;
        self.free.push(v);
        Some(slots.to_vec())
    }

    /// The 4-4 flip removing face `k` of `t = (a, b, c, d)` (`d = t[k]`, `c = t[m0]`) towards
    /// `u = (a, b, c, e)` when `d`, `e`, `a`, `b` are exactly coplanar: the edge `a-b` has exactly four
    /// tetrahedra, `t`, `u`, `v = (a, b, d, f)` across `t`'s face opposite `c` and `w = (a, b, e, f)`
    /// across `u`'s, and they become `(c, d, e, a)`, `(c, d, e, b)`, `(f, d, e, a)`, `(f, d, e, b)`: the
    /// edge `d-e` replaces `a-b` (the 2-2 flip of the planar quadrilateral `a d b e`, on both of its
    /// sides). `None` (nothing changed) unless the configuration is exactly that, every new tetrahedron
    /// is positively oriented and no outer neighbour is one of the four.
    fn flip44(&mut self, t: u32, k: usize, m0: usize) -> Option<Vec<u32>> {
        let (u, s, ku, e) = self.across(t, k)?;
        let tt = self.tets.row(t as usize);
        let ab: Vec<usize> = (0..4).filter(|&m| m != k && m != m0).collect();
        let (a, b, c, d) = (tt[ab[0]], tt[ab[1]], tt[m0], tt[k]);
        let uu = self.tets.row(u as usize);
        // v across t's face (a, b, d), with its fourth vertex f.
        let (v, sv) = self.adj.get(t as usize, m0);
        if v == t || v == u || v as usize >= self.tets.len() {
            return None;
        }
        let vv = shifted(self.tets.row(v as usize), sv);
        let rest: Vec<Image> = vv
            .iter()
            .copied()
            .filter(|x| *x != a && *x != b && *x != d)
            .collect();
        if rest.len() != 1 {
            return None;
        }
        let f = rest[0];
        // w across u's face (a, b, e), which must be (a, b, e, f).
        let jc = uu.iter().position(|&y| y == minus(c, s))?;
        if jc == ku {
            return None;
        }
        let (w, sw0) = self.adj.get(u as usize, jc);
        let sw = plus(sw0, s);
        if [t, u, v].contains(&w) || w as usize >= self.tets.len() {
            return None;
        }
        let ww = shifted(self.tets.row(w as usize), sw);
        if ![a, b, e, f].iter().all(|x| ww.contains(x)) {
            return None;
        }
        // The eight outer faces: each old tetrahedron's faces opposite a and opposite b.
        let olds = [(t, [0, 0, 0]), (u, s), (v, sv), (w, sw)];
        let mut outer: Vec<([Image; 3], (u32, Offset))> = Vec::with_capacity(8);
        for &(x, sx) in &olds {
            let orig = self.tets.row(x as usize);
            let adj = self.adj.row(x as usize);
            for y in [a, b] {
                let j = orig.iter().position(|&q| q == minus(y, sx))?;
                let (nb, sigma) = adj[j];
                if [t, u, v, w].contains(&nb) {
                    return None;
                }
                let face = FACE[j].map(|m| plus_image(orig[m], sx));
                outer.push((face, (nb, plus(sigma, sx))));
            }
        }
        let mut new = [[c, d, e, a], [c, d, e, b], [f, d, e, a], [f, d, e, b]];
        for x in new.iter_mut() {
            match self.orient(*x) {
                o if o > 0 => {}
                o if o < 0 => x.swap(0, 1),
                _ => return None,
            }
        }
        // Every new adjacency first (nothing changes until all are found), then the writes.
        let slots = [t, u, v, w];
        let mut adjs = [[(u32::MAX, [0i8; 3]); 4]; 4];
        let mut backs: Vec<(u32, Offset, [Image; 3], u32)> = Vec::with_capacity(8);
        for (i, x) in new.iter().enumerate() {
            for (j, entry) in adjs[i].iter_mut().enumerate() {
                let face = FACE[j].map(|m| x[m]);
                let inner = (0..4).find(|&i2| i2 != i && face.iter().all(|q| new[i2].contains(q)));
                *entry = match inner {
                    Some(i2) => (slots[i2], [0, 0, 0]),
                    None => {
                        let (_, (nb, sigma)) = *outer
                            .iter()
                            .find(|(g, _)| face.iter().all(|q| g.contains(q)))?;
                        backs.push((nb, sigma, face, slots[i]));
                        (nb, sigma)
                    }
                };
            }
        }
        for &sl in &slots {
            self.save(sl);
        }
        for (i, x) in new.iter().enumerate() {
            self.tets.set_row(slots[i] as usize, *x);
            self.alive[slots[i] as usize] = true;
            self.adj.set_row(slots[i] as usize, adjs[i]);
        }
        for (nb, sigma, face, slot) in backs {
            self.set_back(nb, sigma, face, slot);
        }
        Some(slots.to_vec())
    }

    pub(super) fn alloc(&mut self) -> u32 {
        if let Some(x) = self.free.pop() {
            return x;
        }
        self.tets.push([(0, [0; 3]); 4]);
        self.adj.push([(u32::MAX, [0; 3]); 4]);
        self.alive.push(false);
        (self.tets.len() - 1) as u32
    }
}

impl PeriodicDelaunay {
    /// The options of a rebuild from this triangulation: its gap, a z period recomputed from the points.
    fn rebuild_options(&self) -> Options {
        Options {
            gap: self.gap,
            lz: None,
        }
    }

    /// Adds a node at `point` (inside the box) as node `num_nodes()`, and returns its index.
    /// Implemented as a rebuild on the stored positions (those of the last build or update), so the
    /// z period is recomputed; incremental insertion is future work. On error nothing changes.
    pub fn insert(&mut self, point: Vec3) -> Result<u32, DelaunayError> {
        let mut pts = self.positions.clone();
        pts.push(point);
        *self = PeriodicDelaunay::build_with(&pts, self.periodic_box(), &self.rebuild_options())?;
        Ok((self.n - 1) as u32)
    }

    /// Removes node `node`; the last node takes its index (as `Vec::swap_remove`, so the caller's
    /// arrays stay aligned by doing the same). Implemented as a rebuild on the stored positions (the
    /// z period is recomputed). On error nothing changes.
    pub fn remove(&mut self, node: u32) -> Result<(), DelaunayError> {
        if node as usize >= self.n {
            return Err(DelaunayError::NoSuchNode { node, n: self.n });
        }
        let mut pts = self.positions.clone();
        pts.swap_remove(node as usize);
        *self = PeriodicDelaunay::build_with(&pts, self.periodic_box(), &self.rebuild_options())?;
        Ok(())
    }

    /// The positions the triangulation is Delaunay for (those of the last build or update).
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }
}
