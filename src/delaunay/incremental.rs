//! Inserting and removing nodes without rebuilding: Bowyer–Watson's cavity for an insertion, and for a
//! removal the hole of the node's star filled with the tetrahedra of the local Delaunay triangulation of
//! its link.
//!
//! Both work on the triangulation's own positions (`positions()`, its frame), with the same exact,
//! perturbed predicates as the build, so the result is the Delaunay triangulation of the new point set,
//! up to the same tie-break:
//! - *insertion* of `q`: the tetrahedra whose circumsphere holds `q` (perturbed) form a connected,
//!   star-shaped cavity; it is replaced by `q` joined to each of its boundary faces;
//! - *removal* of `v`: the tetrahedra of `DT(P \ v)` filling the hole left by `v`'s star are Delaunay
//!   for the link vertices alone (their spheres are empty of all of `P \ v`), and the star's boundary faces
//!   are faces of both, so the hole is exactly the tetrahedra of `DT(link)` reached from the boundary faces
//!   on `v`'s side without crossing them.
//!
//! Everything is done in the frame of one image of the new or removed node; a cavity or star that meets
//! two images of one tetrahedron (a box too small for it) is refused, and so is anything unexpected
//! (a flat new tetrahedron, a hole that does not close): the caller then rebuilds. On refusal nothing
//! changes. A removed node keeps its index with no tetrahedron until [`PeriodicDelaunay::compact_nodes`].

use super::bowyer_watson::CloudTriangulation;
use super::fxhash::FxHashMap;
use super::predicates::{narrow_offset, Frame, Image, OFFSET_BOUND};
use super::update::{Mesh, Undo};
use super::{Offset, PeriodicDelaunay, FACE};
use crate::geometry::Vec3;

/// A face of a cavity's boundary: the cavity tetrahedron, the face's local index, the new tetrahedron
/// joined to the face (in the seed's frame), the neighbour outside with its shift into that frame, and
/// the shift of the neighbour's entry pointing back at the cavity tetrahedron.
type BoundaryFace = (u32, usize, [Image; 4], (u32, Offset), Offset);

#[inline]
fn add(a: Offset, b: Offset) -> Offset {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// A shift across the cavity or the star (`su + st`), refused when beyond `OFFSET_BOUND` (so that the
/// tetrahedra shifted by it keep their offsets within a byte; never seen: the shifts are a period or
/// two).
#[inline]
fn add_checked(su: Offset, st: Offset) -> Result<Offset, Refused> {
    let s = [0, 1, 2].map(|k| i32::from(su[k]) + i32::from(st[k]));
    narrow_offset(s).ok_or(Refused("shifts beyond what an image can hold"))
}

#[inline]
fn shifted(v: [Image; 4], s: Offset) -> [Image; 4] {
    v.map(|(m, o)| (m, add(o, s)))
}

/// The entry of the outside neighbour `u` (shift `su` into the new tetrahedron's frame) that points
/// across face `k` of the new tetrahedron `w`: found by the face's vertices, and checked to be the entry
/// that pointed at the old tetrahedron, `old`, before the change. Not by `old` alone: the new
/// tetrahedra reuse the old ones' slots, so after an earlier back pointer was rewritten two entries of
/// `u` can name the same slot with the same shift (a neighbour of two old tetrahedra), and a search by
/// value could rewrite the wrong one.
fn back_entry(
    mesh: &Mesh<'_>,
    u: u32,
    su: Offset,
    w: [Image; 4],
    k: usize,
    old: (u32, Offset),
) -> Option<usize> {
    let j = mesh.face_entry(u, su, FACE[k].map(|m| w[m]))?;
    (mesh.adj.get(u as usize, j) == old).then_some(j)
}

/// The `idx`-th slot for a new tetrahedron: a freed one while they last, then a new one; saved.
fn take_slot(mesh: &mut Mesh<'_>, slots: &mut Vec<u32>, idx: usize) -> u32 {
    let slot = if idx < slots.len() {
        slots[idx]
    } else {
        let s = mesh.alloc();
        slots.push(s);
        s
    };
    mesh.save(slot);
    slot
}

/// Why an incremental change was refused (the caller rebuilds).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Refused(pub &'static str);

impl PeriodicDelaunay {
    fn frame_with(&self, extra: &[Vec3]) -> Frame<'static> {
        let mut base = self.positions.clone();
        base.extend_from_slice(extra);
        self.frame(base)
    }

    /// Moves the tetrahedra into a mesh with an open undo log.
    pub(super) fn open_mesh<'a>(&mut self, f: &'a Frame<'a>) -> Mesh<'a> {
        let n_t = self.tets.len();
        Mesh {
            f,
            ws: None,
            tets: std::mem::take(&mut self.tets),
            adj: std::mem::take(&mut self.adjacent),
            alive: vec![true; n_t],
            free: Vec::new(),
            corrupt: false,
            far: std::cell::Cell::new(false),
            undo: Some(Undo {
                len: n_t,
                saved: Vec::new(),
                stamp: vec![false; n_t],
            }),
        }
    }

    fn abort(&mut self, mut mesh: Mesh<'_>, why: &'static str) -> Refused {
        mesh.rollback();
        self.tets = mesh.tets;
        self.adjacent = mesh.adj;
        Refused(why)
    }

    /// Inserts node `m` at `p` (in the triangulation's frame): `m` is either `num_nodes()` (appended) or
    /// a node removed by [`PeriodicDelaunay::remove_node`] and not yet compacted. Returns the final
    /// indices of the tetrahedra made.
    pub fn insert_node(&mut self, m: u32, p: Vec3) -> Result<Vec<u32>, Refused> {
        if !p.iter().all(|c| c.is_finite()) {
            return Err(Refused("non-finite position"));
        }
        let append = m as usize == self.n;
        if !append && (m as usize > self.n || self.tets.rows().any(|v| v.iter().any(|x| x.0 == m)))
        {
            return Err(Refused("node index in use"));
        }
        let f = if append {
            self.frame_with(&[p])
        } else {
            let mut f = self.frame_with(&[]);
            f.base.to_mut()[m as usize] = p;
            f
        };
        let (len, sh) = (f.len, f.shear);
        // The image of q nearest to a point (z first: a z period also shears x and y).
        let near = |c: [f64; 3]| -> Image {
            // (Saturating casts: an image beyond `OFFSET_BOUND` is no point's nearest, and is skipped.)
            let oz = ((c[2] - p[2]) / len[2]).round() as i8;
            let o = [0, 1].map(|k| ((c[k] - p[k] - oz as f64 * sh[k]) / len[k]).round() as i8);
            (m, [o[0], o[1], oz])
        };
        // A tetrahedron in conflict, with q's image in its frame.
        let mut seed = None;
        for (t, v) in self.tets.rows().enumerate() {
            let q = near(f.coord(v[0]));
            if q.1.iter().any(|&x| i32::from(x).abs() > OFFSET_BOUND) {
                continue;
            }
            if f.insphere_sos([v[1], v[0], v[2], v[3], q]) > 0 {
                seed = Some((t as u32, q));
                break;
            }
        }
        let Some((t0, q)) = seed else {
            return Err(Refused("no tetrahedron in conflict"));
        };
        // The cavity, every tetrahedron in the seed's frame (shift[t] takes t's offsets there).
        let mut shift: Vec<Option<Offset>> = vec![None; self.tets.len()];
        let mut cavity = vec![t0];
        shift[t0 as usize] = Some([0; 3]);
        // Boundary faces: (cavity tetrahedron, the face's local index, the new tetrahedron q joined to the
        // face in the seed's frame, the neighbour outside with its shift into that frame, and the shift
        // of the neighbour's entry pointing back at the cavity tetrahedron).
        let mut boundary: Vec<BoundaryFace> = Vec::new();
        let mut i = 0;
        while i < cavity.len() {
            let t = cavity[i];
            i += 1;
            let st = shift[t as usize].unwrap_or([0; 3]);
            for k in 0..4 {
                let (u, su) = self.adjacent.get(t as usize, k);
                let s = add_checked(su, st)?;
                match shift[u as usize] {
                    Some(x) if x == s => continue,
                    Some(_) => return Err(Refused("cavity meets two images of a tetrahedron")),
                    None => {}
                }
                let w = shifted(self.tets.row(u as usize), s);
                if f.insphere_sos([w[1], w[0], w[2], w[3], q]) > 0 {
                    shift[u as usize] = Some(s);
                    cavity.push(u);
                } else {
                    let mut new = shifted(self.tets.row(t as usize), st);
                    new[k] = q;
                    boundary.push((t, k, new, (u, s), [-su[0], -su[1], -su[2]]));
                }
            }
        }
        // A boundary neighbour that is itself in the cavity under another image: refused.
        if boundary.iter().any(|b| cavity.contains(&b.3 .0)) {
            return Err(Refused("cavity meets two images of a tetrahedron"));
        }
        let mut mesh = self.open_mesh(&f);
        let mut slots: Vec<u32> = cavity.clone();
        for &c in &cavity {
            mesh.save(c);
            mesh.alive[c as usize] = false;
        }
        let mut edge_face: FxHashMap<[Image; 2], (u32, usize)> = FxHashMap::default();
        for (idx, &(t, k, w, (u, su), back_old)) in boundary.iter().enumerate() {
            if mesh.orient(w) <= 0 {
                return Err(self.abort(mesh, "flat new tetrahedron"));
            }
            let slot = take_slot(&mut mesh, &mut slots, idx);
            mesh.tets.set_row(slot as usize, w);
            mesh.alive[slot as usize] = true;
            let mut a = [(u32::MAX, [0i8; 3]); 4];
            a[k] = (u, su);
            // Back pointer in the outside neighbour (frame of u: minus su).
            match back_entry(&mesh, u, su, w, k, (t, back_old)) {
                Some(j) => {
                    mesh.save(u);
                    mesh.adj
                        .set(u as usize, j, (slot, [-su[0], -su[1], -su[2]]));
                }
                None => return Err(self.abort(mesh, "inconsistent adjacency")),
            }
            for (j, aj) in a.iter_mut().enumerate() {
                if j == k {
                    continue;
                }
                let mut e: Vec<Image> =
                    (0..4).filter(|&x| x != j && x != k).map(|x| w[x]).collect();
                e.sort_unstable();
                let key = [e[0], e[1]];
                match edge_face.remove(&key) {
                    Some((other, oj)) => {
                        *aj = (other, [0; 3]);
                        mesh.adj.set(other as usize, oj, (slot, [0; 3]));
                    }
                    None => {
                        edge_face.insert(key, (slot, j));
                    }
                }
            }
            mesh.adj.set_row(slot as usize, a);
        }
        if !edge_face.is_empty() {
            return Err(self.abort(mesh, "cavity boundary is not closed"));
        }
        // Cavity slots not reused stay dead (filled by `finalize`).
        if append {
            self.n += 1;
            self.positions.push(p);
        } else {
            self.positions[m as usize] = p;
        }
        let changed = self.finalize(mesh, &[m]);
        Ok(changed)
    }

    /// Removes node `v` from the triangulation: its star is replaced by the local Delaunay
    /// triangulation of its link. The node keeps its index, in no tetrahedron, until
    /// [`PeriodicDelaunay::compact_nodes`]. Returns the final indices of the tetrahedra made.
    pub fn remove_node(&mut self, v: u32) -> Result<Vec<u32>, Refused> {
        let Some(t0) = self.tets.rows().position(|w| w.iter().any(|x| x.0 == v)) else {
            return Err(Refused("node in no tetrahedron"));
        };
        let vi = self
            .tets
            .row(t0)
            .iter()
            .copied()
            .find(|x| x.0 == v)
            .unwrap_or((v, [0; 3]));
        // The star of the image vi, every tetrahedron in t0's frame.
        let mut shift: Vec<Option<Offset>> = vec![None; self.tets.len()];
        let mut star = vec![t0 as u32];
        shift[t0] = Some([0; 3]);
        // Link faces: (star tetrahedron, local index of v in it, outside neighbour and its shift into
        // t0's frame, the shift of the neighbour's entry pointing back at the star tetrahedron).
        let mut link: Vec<(u32, usize, (u32, Offset), Offset)> = Vec::new();
        let mut i = 0;
        while i < star.len() {
            let t = star[i];
            i += 1;
            let st = shift[t as usize].unwrap_or([0; 3]);
            let w = shifted(self.tets.row(t as usize), st);
            let Some(kv) = w.iter().position(|&x| x == vi) else {
                return Err(Refused("star is not closed around one image"));
            };
            if w.iter().filter(|x| x.0 == v).count() != 1 {
                return Err(Refused("node joined to its own image"));
            }
            for k in 0..4 {
                let (u, su) = self.adjacent.get(t as usize, k);
                let s = add_checked(su, st)?;
                if k == kv {
                    link.push((t, k, (u, s), [-su[0], -su[1], -su[2]]));
                    continue;
                }
                match shift[u as usize] {
                    Some(x) if x == s => {}
                    Some(_) => return Err(Refused("star meets two images of a tetrahedron")),
                    None => {
                        shift[u as usize] = Some(s);
                        star.push(u);
                    }
                }
            }
        }
        if link.iter().any(|&(_, _, (u, _), _)| star.contains(&u)) {
            return Err(Refused("star meets two images of a tetrahedron"));
        }
        // Link vertices (images in t0's frame).
        let mut verts: Vec<Image> = Vec::new();
        for &t in &star {
            let w = shifted(
                self.tets.row(t as usize),
                shift[t as usize].unwrap_or([0; 3]),
            );
            for x in w {
                if x != vi && !verts.contains(&x) {
                    verts.push(x);
                }
            }
        }
        if verts.iter().any(|x| x.0 == v) {
            return Err(Refused("link holds another image of the node"));
        }
        // Local Delaunay triangulation of the link vertices inside a super-tetrahedron.
        let f0 = self.frame_with(&[]);
        let coords: Vec<[f64; 3]> = verts.iter().map(|&x| f0.coord(x)).collect();
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for c in &coords {
            for k in 0..3 {
                lo[k] = lo[k].min(c[k]);
                hi[k] = hi[k].max(c[k]);
            }
        }
        let centre = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
        let h = 0.5 * ((0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>()).sqrt() + 1.0;
        let size = (20.0 * h * 3f64.sqrt()).ceil();
        let dirs = [
            [1.0, 1.0, 1.0],
            [1.0, -1.0, -1.0],
            [-1.0, 1.0, -1.0],
            [-1.0, -1.0, 1.0],
        ];
        let sup: Vec<Vec3> = dirs
            .iter()
            .map(|d| [0, 1, 2].map(|k| centre[k] + size * d[k]))
            .collect();
        let fl = self.frame_with(&sup);
        let n = self.n as u32;
        let mut sv: Vec<Image> = (0..4).map(|i| (n + i, [0, 0, 0])).collect();
        if fl.orient3d([sv[0], sv[1], sv[2], sv[3]]) < 0 {
            sv.swap(0, 1);
        }
        let mut pts = verts.clone();
        pts.extend(sv);
        let mut local = CloudTriangulation::new(pts, &fl);
        for p in 0..verts.len() as u32 {
            if !local.insert(&fl, p) {
                return Err(Refused("local triangulation failed"));
            }
        }
        // Local tetrahedra by face, and the link faces by their vertex sets.
        let nv = verts.len() as u32;
        let key3 = |mut a: [u32; 3]| {
            a.sort_unstable();
            a
        };
        let index_of = |x: Image| verts.iter().position(|&y| y == x).map(|i| i as u32);
        let mut link_face: FxHashMap<[u32; 3], usize> = FxHashMap::default();
        for (li, &(t, kv, _, _)) in link.iter().enumerate() {
            let w = shifted(
                self.tets.row(t as usize),
                shift[t as usize].unwrap_or([0; 3]),
            );
            let face = FACE[kv].map(|m| w[m]);
            let Some(ids) = face
                .iter()
                .map(|&x| index_of(x))
                .collect::<Option<Vec<u32>>>()
            else {
                return Err(Refused("link face vertex missing"));
            };
            link_face.insert(key3([ids[0], ids[1], ids[2]]), li);
        }
        // Flood the hole from each link face's inner side (v's side) without crossing link faces.
        let face_of = |lt: usize, k: usize| -> [u32; 3] {
            let w = local.verts[lt];
            key3(
                [0, 1, 2, 3]
                    .iter()
                    .filter(|&&j| j != k)
                    .map(|&j| w[j])
                    .collect::<Vec<_>>()
                    .try_into()
                    .unwrap_or([0; 3]),
            )
        };
        let mut in_hole = vec![false; local.verts.len()];
        let mut hole: Vec<usize> = Vec::new();
        // For each link face: the local tetrahedron holding it on v's side.
        let mut link_tet: Vec<Option<(usize, usize)>> = vec![None; link.len()];
        for lt in 0..local.verts.len() {
            if !local.alive[lt] {
                continue;
            }
            for k in 0..4 {
                let key = face_of(lt, k);
                if let Some(&li) = link_face.get(&key) {
                    // Same side as v: the local tetrahedron's vertex opposite the face and v are on the
                    // same side of the face's plane.
                    let (t, kv, _, _) = link[li];
                    let w = shifted(
                        self.tets.row(t as usize),
                        shift[t as usize].unwrap_or([0; 3]),
                    );
                    let mut with_x = w;
                    with_x[kv] = local.points[local.verts[lt][k] as usize];
                    if fl.orient3d([with_x[1], with_x[0], with_x[2], with_x[3]]) > 0 {
                        if link_tet[li].is_some() {
                            return Err(Refused("link face held twice on one side"));
                        }
                        link_tet[li] = Some((lt, k));
                    }
                }
            }
        }
        let mut stack: Vec<usize> = Vec::new();
        for lt in link_tet.iter() {
            let Some((lt, _)) = *lt else {
                return Err(Refused("link face not in the local triangulation"));
            };
            if !in_hole[lt] {
                in_hole[lt] = true;
                stack.push(lt);
            }
        }
        while let Some(lt) = stack.pop() {
            hole.push(lt);
            if local.verts[lt].iter().any(|&x| x >= nv) {
                return Err(Refused("hole leaks to the super-tetrahedron"));
            }
            for k in 0..4 {
                if link_face.contains_key(&face_of(lt, k)) {
                    continue;
                }
                let u = local.nbr[lt][k] as usize;
                if u >= local.verts.len() || !local.alive[u] {
                    return Err(Refused("hole leaks"));
                }
                if !in_hole[u] {
                    in_hole[u] = true;
                    stack.push(u);
                }
            }
        }
        hole.sort_unstable();
        // Replace the star by the hole's tetrahedra, in t0's frame.
        let mut mesh = self.open_mesh(&f0);
        for &s in &star {
            mesh.save(s);
            mesh.alive[s as usize] = false;
        }
        let mut slot_of: FxHashMap<usize, u32> = FxHashMap::default();
        let mut slots = star.clone();
        for (idx, &lt) in hole.iter().enumerate() {
            let slot = take_slot(&mut mesh, &mut slots, idx);
            let lv = local.verts[lt];
            // Local tetrahedra have robust's orientation: swap two vertices for the output one.
            let w = [lv[1], lv[0], lv[2], lv[3]].map(|x| local.points[x as usize]);
            if mesh.orient(w) <= 0 {
                return Err(self.abort(mesh, "flat hole tetrahedron"));
            }
            mesh.tets.set_row(slot as usize, w);
            mesh.alive[slot as usize] = true;
            slot_of.insert(lt, slot);
        }
        for &lt in &hole {
            let slot = slot_of[&lt];
            let mut a = [(u32::MAX, [0i8; 3]); 4];
            for (kout, kloc) in [(0usize, 1usize), (1, 0), (2, 2), (3, 3)] {
                // Output local index kout is local vertex kloc (the swap above).
                let key = face_of(lt, kloc);
                if let Some(&li) = link_face.get(&key) {
                    if link_tet[li].map(|x| x.0) != Some(lt) {
                        return Err(self.abort(mesh, "link face on the wrong side"));
                    }
                    let (t, _, (u, su), back_old) = link[li];
                    a[kout] = (u, su);
                    match back_entry(
                        &mesh,
                        u,
                        su,
                        mesh.tets.row(slot as usize),
                        kout,
                        (t, back_old),
                    ) {
                        Some(j) => {
                            mesh.save(u);
                            mesh.adj
                                .set(u as usize, j, (slot, [-su[0], -su[1], -su[2]]));
                        }
                        None => return Err(self.abort(mesh, "inconsistent adjacency")),
                    }
                } else {
                    let nb = local.nbr[lt][kloc] as usize;
                    match slot_of.get(&nb) {
                        Some(&s) => a[kout] = (s, [0; 3]),
                        None => return Err(self.abort(mesh, "hole neighbour missing")),
                    }
                }
            }
            mesh.adj.set_row(slot as usize, a);
        }
        let dirty: Vec<u32> = verts.iter().map(|x| x.0).chain([v]).collect();
        let changed = self.finalize(mesh, &dirty);
        Ok(changed)
    }

    /// Drops the nodes with `keep[i] == false` (they must be in no tetrahedron: removed by
    /// [`PeriodicDelaunay::remove_node`]) and renumbers the others in order, as `Vec::retain` does.
    pub fn compact_nodes(&mut self, keep: &[bool]) -> Result<(), Refused> {
        if keep.len() != self.n {
            return Err(Refused("keep has the wrong length"));
        }
        let mut index = vec![u32::MAX; self.n];
        let mut next = 0u32;
        for (i, &k) in keep.iter().enumerate() {
            if k {
                index[i] = next;
                next += 1;
            }
        }
        if self
            .tets
            .nodes()
            .any(|v| v.iter().any(|&x| index[x as usize] == u32::MAX))
        {
            return Err(Refused("a dropped node is still in a tetrahedron"));
        }
        for t in 0..self.tets.len() {
            for k in 0..4 {
                let x = self.tets.tet(t, k);
                self.tets.set_tet(t, k, index[x as usize]);
            }
        }
        for e in self.edges.iter_mut() {
            e.i = index[e.i as usize];
            e.j = index[e.j as usize];
        }
        let mut k = 0;
        self.positions.retain(|_| {
            k += 1;
            keep[k - 1]
        });
        self.n = next as usize;
        self.invalidate_neighbours();
        Ok(())
    }
}
