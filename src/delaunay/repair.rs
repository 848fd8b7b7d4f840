//! Local repair in place: Lawson flips started from the faces known to fail, for positions read
//! through a renaming of the node offsets (the connectivity's stored positions, which may have wrapped
//! since the triangulation's frame was fixed).
//!
//! `update` (in `update.rs`) re-checks every face, copies the mesh, and renumbers every tetrahedron;
//! that is what a step costs when the check fails. Here the caller has already found the failing faces
//! (with the skin certificate, `certificate.rs`, every other face is known to pass), so the flips start
//! from them, only the tetrahedra the flips made are re-verified, the dead slots are filled from the
//! end, only the changed tetrahedra are normalised, and the edge list is patched around the nodes whose
//! tetrahedra changed. On any failure the flips are undone from a log and the caller falls back to
//! `update`.

use super::build::normalise;
use super::predicates::{Frame, Image};
use super::update::{Mesh, RebuildReason, Undo};
use super::{Edge, Offset, PeriodicDelaunay};

/// What a local repair did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Repair {
    /// Flips made (2-3 and 3-2).
    pub flips: usize,
    /// Final indices of the tetrahedra that are new or moved (their predicates need new certificates);
    /// every other tetrahedron kept its index, vertices and frame.
    pub changed: Vec<u32>,
}

impl PeriodicDelaunay {
    /// Repairs the triangulation for the points `f.base`, read through the renaming `ws` (the image
    /// `(v, o)` of the triangulation is the point `f.base[v] + (o - ws[v]) . L` in x and y; `f.len` must
    /// be this triangulation's periods), by Lawson flips from `seeds` (faces `(t, k)` that may fail).
    ///
    /// Precondition, the caller's: every tetrahedron is positively oriented and every face not in
    /// `seeds` is locally Delaunay at these points. Then, on success, every face is locally Delaunay
    /// (the flips' new faces are re-verified exactly), so the triangulation is the Delaunay
    /// triangulation of the points. `positions()` becomes the points in the triangulation's frame
    /// (rounded: `base[v] - ws[v] . L`). On failure (a face that no 2-3, 3-2 or 4-4 flip can
    /// remove, a flip that would touch one tetrahedron twice) nothing changes.
    pub fn repair_mapped(
        &mut self,
        f: &Frame,
        ws: &[[i32; 2]],
        seeds: &[(u32, u8)],
    ) -> Result<Repair, RebuildReason> {
        debug_assert_eq!(f.base.len(), self.n);
        debug_assert_eq!(ws.len(), self.n);
        let mut mesh = self.open_mesh(f);
        mesh.ws = Some(ws);
        let result = lawson(&mut mesh, seeds);
        let flips = match result {
            Ok(flips) if !mesh.far.get() => flips,
            result => {
                let r = result.err().unwrap_or(RebuildReason::FarOffset);
                mesh.rollback();
                self.tets = mesh.tets;
                self.adjacent = mesh.adj;
                return Err(r);
            }
        };
        let changed = self.finalize(mesh, &[]);
        let (lx, ly) = (self.lx, self.ly);
        for (i, p) in self.positions.iter_mut().enumerate() {
            let b = f.base[i];
            *p = [
                b[0] - ws[i][0] as f64 * lx,
                b[1] - ws[i][1] as f64 * ly,
                b[2],
            ];
        }
        Ok(Repair { flips, changed })
    }
}

impl PeriodicDelaunay {
    /// Commits a mesh whose changes were logged in its undo log: fills the dead slots from the end,
    /// normalises the frames of the changed tetrahedra (translating the shifts that refer to them), and
    /// patches the edge list around the nodes of the changed tetrahedra (and `extra_dirty`). Returns the
    /// final indices of the tetrahedra that are new or moved.
    pub(super) fn finalize(&mut self, mut mesh: Mesh<'_>, extra_dirty: &[u32]) -> Vec<u32> {
        let undo = mesh.undo.take().unwrap_or(Undo {
            len: mesh.tets.len(),
            saved: Vec::new(),
            stamp: Vec::new(),
        });
        // Slots whose tetrahedron changed: new ones beyond the old length and saved ones whose vertices
        // differ (a slot saved only for its adjacency keeps its tetrahedron).
        let mut old_tets: Vec<[Image; 4]> = Vec::new();
        let mut changed: Vec<u32> = Vec::new();
        for &(s, t, _, alive) in &undo.saved {
            if !alive || mesh.tets.row(s as usize) != t || !mesh.alive[s as usize] {
                changed.push(s);
                if alive {
                    old_tets.push(t);
                }
            }
        }
        changed.extend(undo.len as u32..mesh.tets.len() as u32);
        // Fill the dead slots from the end; the moved tetrahedra keep their frame.
        let mut holes: Vec<u32> = changed
            .iter()
            .copied()
            .filter(|&s| !mesh.alive[s as usize])
            .collect();
        holes.sort_unstable();
        let mut renumber: Vec<(u32, u32)> = Vec::new();
        for &h in &holes {
            while !mesh.tets.is_empty() && !mesh.alive[mesh.tets.len() - 1] {
                pop(&mut mesh);
            }
            if h as usize >= mesh.tets.len() {
                break;
            }
            // `h` is dead and below the end, the last slot alive: it moves down into the hole.
            let last = (mesh.tets.len() - 1) as u32;
            move_slot(&mut mesh, last, h);
            renumber.push((last, h));
            pop(&mut mesh);
        }
        while !mesh.tets.is_empty() && !mesh.alive[mesh.tets.len() - 1] {
            pop(&mut mesh);
        }
        let len = mesh.tets.len();
        let mut changed: Vec<u32> = changed
            .into_iter()
            .map(|s| {
                renumber
                    .iter()
                    .find(|&&(from, _)| from == s)
                    .map_or(s, |&(_, to)| to)
            })
            .filter(|&s| (s as usize) < len)
            .collect();
        changed.extend(renumber.iter().map(|&(_, to)| to));
        changed.sort_unstable();
        changed.dedup();
        // Normalise the frames of the changed tetrahedra and translate the shifts that refer to them.
        let mut shift_of = vec![[0i8; 3]; changed.len()];
        for (i, &t) in changed.iter().enumerate() {
            let (nv, a) = normalise(mesh.tets.row(t as usize));
            mesh.tets.set_row(t as usize, nv);
            shift_of[i] = a;
        }
        let a_of = |t: u32| -> Offset { changed.binary_search(&t).map_or([0; 3], |i| shift_of[i]) };
        // The back entries of the unchanged neighbours are found before any is rewritten: a neighbour
        // sharing two faces with one changed tetrahedron has two entries naming it, and a rewritten
        // one could match the search for the other.
        let mut backs: Vec<(u32, usize, Offset)> = Vec::new();
        for (i, &t) in changed.iter().enumerate() {
            let at = shift_of[i];
            for k in 0..4 {
                let (u, s) = mesh.adj.get(t as usize, k);
                let au = a_of(u);
                let ns = [0, 1, 2].map(|d| s[d] + at[d] - au[d]);
                mesh.adj.set(t as usize, k, (u, ns));
                if changed.binary_search(&u).is_err() {
                    let back = [-s[0], -s[1], -s[2]];
                    if let Some(j) = (0..4).find(|&j| mesh.adj.get(u as usize, j) == (t, back)) {
                        backs.push((u, j, [-ns[0], -ns[1], -ns[2]]));
                    }
                }
            }
        }
        for (u, j, s) in backs {
            mesh.adj.set_shift(u as usize, j, s);
        }
        if extra_dirty.is_empty() {
            self.patch_edges_after_flips(&mesh, &changed, &old_tets);
            self.tets = mesh.tets;
            self.adjacent = mesh.adj;
            self.invalidate_neighbours();
            return changed;
        }
        // Patch the edge list around the nodes whose tetrahedra changed.
        let mut dirty = vec![false; self.n];
        for &x in extra_dirty {
            dirty[x as usize] = true;
        }
        for v in old_tets
            .iter()
            .map(|v| v.map(|x| x.0))
            .chain(changed.iter().map(|&t| mesh.tets.tets(t as usize)))
        {
            for x in v {
                dirty[x as usize] = true;
            }
        }
        let mut fresh: Vec<Edge> = Vec::new();
        for v in &mesh.tets {
            if !v.iter().any(|x| dirty[x.0 as usize]) {
                continue;
            }
            for i in 0..4 {
                for j in i + 1..4 {
                    if dirty[v[i].0 as usize] || dirty[v[j].0 as usize] {
                        fresh.push(Edge::between(v[i], v[j]));
                    }
                }
            }
        }
        fresh.sort_unstable();
        fresh.dedup();
        self.edges
            .retain(|e| !dirty[e.i as usize] && !dirty[e.j as usize]);
        merge_into(&mut self.edges, &fresh);
        self.tets = mesh.tets;
        self.adjacent = mesh.adj;
        self.invalidate_neighbours();
        changed
    }

    /// The edge list after flips alone (no node added or removed): the changed tetrahedra `changed`
    /// (their new contents in `mesh`) triangulate the same region as `old_tets` did, with the same
    /// boundary faces. So an edge can appear only in a new tetrahedron, and an edge of an old one
    /// survives exactly when it is in a new one: if an unchanged tetrahedron keeps it, it lies on the
    /// region's boundary, so it is an edge of a boundary face, which is a face of a new tetrahedron.
    /// Only those few edges are sorted; the list is patched in place (a new list was, at 10^5 nodes, 84
    /// bytes per node more in every step's transient).
    fn patch_edges_after_flips(
        &mut self,
        mesh: &Mesh<'_>,
        changed: &[u32],
        old_tets: &[[Image; 4]],
    ) {
        let edges_of = |v: &[Image; 4], out: &mut Vec<Edge>| {
            for i in 0..4 {
                for j in i + 1..4 {
                    out.push(Edge::between(v[i], v[j]));
                }
            }
        };
        let mut new_edges: Vec<Edge> = Vec::with_capacity(6 * changed.len());
        for &t in changed {
            edges_of(&mesh.tets.row(t as usize), &mut new_edges);
        }
        new_edges.sort_unstable();
        new_edges.dedup();
        let mut gone: Vec<Edge> = Vec::with_capacity(6 * old_tets.len());
        for v in old_tets {
            edges_of(v, &mut gone);
        }
        gone.sort_unstable();
        gone.dedup();
        gone.retain(|e| new_edges.binary_search(e).is_err());
        // The old edges but those gone and those listed new (no edge is both), then the new ones
        // merged in: the old edges, less the gone ones, with the new ones, sorted.
        let (mut g, mut a) = (0, 0);
        self.edges.retain(|e| {
            while a < new_edges.len() && new_edges[a] < *e {
                a += 1;
            }
            if a < new_edges.len() && new_edges[a] == *e {
                a += 1;
                return false;
            }
            while g < gone.len() && gone[g] < *e {
                g += 1;
            }
            !(g < gone.len() && gone[g] == *e)
        });
        merge_into(&mut self.edges, &new_edges);
    }
}

/// Lawson's queue from the seeds; then every face of every new tetrahedron is verified, and every
/// failing face no flip could remove is checked again (an error if it still fails).
pub(super) fn lawson(mesh: &mut Mesh<'_>, seeds: &[(u32, u8)]) -> Result<usize, RebuildReason> {
    let mut queue: Vec<(u32, usize)> = seeds.iter().map(|&(t, k)| (t, k as usize)).collect();
    let mut created: Vec<u32> = Vec::new();
    // Failing faces no flip could remove (yet): checked again at the end.
    let mut stuck: Vec<(u32, usize)> = Vec::new();
    let mut flips = 0;
    let cap = 20 * mesh.tets.len() + 100;
    while let Some((t, k)) = queue.pop() {
        if t as usize >= mesh.tets.len() || !mesh.alive[t as usize] || !mesh.violates(t, k)? {
            continue;
        }
        let Some(new) = mesh.flip(t, k) else {
            stuck.push((t, k));
            continue;
        };
        flips += 1;
        if flips > cap || mesh.corrupt {
            return Err(RebuildReason::FlipFailed);
        }
        for x in new {
            created.push(x);
            for j in 0..4 {
                queue.push((x, j));
            }
        }
    }
    if mesh.corrupt {
        return Err(RebuildReason::FlipFailed);
    }
    created.sort_unstable();
    created.dedup();
    for &t in &created {
        if !mesh.alive[t as usize] {
            continue;
        }
        if mesh.orient(mesh.tets.row(t as usize)) <= 0 {
            return Err(RebuildReason::Inverted);
        }
        for k in 0..4 {
            let u = mesh.adj.tet(t as usize, k) as usize;
            if u >= mesh.alive.len() || !mesh.alive[u] {
                return Err(RebuildReason::FlipFailed);
            }
            if mesh.violates(t, k)? {
                return Err(RebuildReason::NotDelaunay);
            }
        }
    }
    for &(t, k) in &stuck {
        if mesh.alive[t as usize] && mesh.violates(t, k)? {
            return Err(RebuildReason::NotDelaunay);
        }
    }
    Ok(flips)
}

fn pop(mesh: &mut Mesh<'_>) {
    mesh.tets.pop();
    mesh.adj.pop();
    mesh.alive.pop();
}

/// Moves the live tetrahedron `from` into the dead slot `to`, repointing its neighbours.
fn move_slot(mesh: &mut Mesh<'_>, from: u32, to: u32) {
    let (f, t) = (from as usize, to as usize);
    let moved = mesh.tets.row(f);
    mesh.tets.set_row(t, moved);
    let moved = mesh.adj.row(f);
    mesh.adj.set_row(t, moved);
    mesh.alive[t] = true;
    mesh.alive[f] = false;
    for k in 0..4 {
        let (u, s) = mesh.adj.get(t, k);
        if u == from {
            // Adjacent to itself (a tiny box): the entry moves with it.
            mesh.adj.set_tet(t, k, to);
            continue;
        }
        let back = [-s[0], -s[1], -s[2]];
        if let Some(j) = (0..4).find(|&j| mesh.adj.get(u as usize, j) == (from, back)) {
            mesh.adj.set_tet(u as usize, j, to);
        }
    }
}

/// Merges two sorted lists into one sorted list (the edge lists of a repair, of the two
/// triangulations of `cell_triangulation`).
/// Merges the sorted `b` into the sorted `a`, in place (from the back; on equal entries `a`'s
/// first, as [`merge`]); room is made, when there is not enough, with 1/64 of the length to spare.
pub(crate) fn merge_into<T: Ord + Copy>(a: &mut Vec<T>, b: &[T]) {
    merge_into_by(a, b, T::cmp)
}

/// [`merge_into`] in the order `order`.
pub(crate) fn merge_into_by<T: Copy>(
    a: &mut Vec<T>,
    b: &[T],
    order: impl Fn(&T, &T) -> std::cmp::Ordering,
) {
    if b.is_empty() {
        return;
    }
    let n = a.len();
    if a.capacity() < n + b.len() {
        a.reserve_exact(b.len() + (n + b.len()) / 64);
    }
    // Placeholders for the merged tail, overwritten below.
    a.extend_from_slice(b);
    let (mut i, mut j, mut w) = (n, b.len(), n + b.len());
    while j > 0 {
        w -= 1;
        if i > 0 && order(&a[i - 1], &b[j - 1]).is_gt() {
            a[w] = a[i - 1];
            i -= 1;
        } else {
            a[w] = b[j - 1];
            j -= 1;
        }
    }
}

/// The sorted union of two sorted lists, into a new one (the reference of [`merge_into`]'s tests).
#[cfg(test)]
pub(crate) fn merge<T: Ord + Copy>(a: Vec<T>, b: Vec<T>) -> Vec<T> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        if a[i] <= b[j] {
            out.push(a[i]);
            i += 1;
        } else {
            out.push(b[j]);
            j += 1;
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
    out
}

#[cfg(test)]
mod tests {
    use super::{merge, merge_into};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The in-place merge gives the merged list `merge` makes, room or not, ties and empty lists
    /// included.
    #[test]
    fn merging_in_place_equals_merging_into_a_new_list() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for case in 0..200 {
            let sorted = |rng: &mut ChaCha8Rng, n: usize| {
                let mut v: Vec<(u32, i8)> = (0..n)
                    .map(|_| (rng.random_range(0..40), rng.random_range(-1..=1)))
                    .collect();
                v.sort_unstable();
                v
            };
            let (na, nb) = (rng.random_range(0..30), rng.random_range(0..30));
            let (a, b) = (sorted(&mut rng, na), sorted(&mut rng, nb));
            let want = merge(a.clone(), b.clone());
            let mut got = a.clone();
            if case % 2 == 0 {
                got.reserve_exact(b.len());
            }
            merge_into(&mut got, &b);
            assert_eq!(got, want, "{a:?} + {b:?}");
        }
    }
}
