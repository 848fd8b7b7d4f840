//! Four `(u32, offset)` entries per tetrahedron, compactly ([`Quads`]): its vertices (the images of
//! `PeriodicDelaunay::tetrahedra`, normalised so that the smallest is at offset zero) or its
//! neighbours (for face `k` of tetrahedron `t`, the tetrahedron `u` across it and the shift that takes
//! `u`'s offsets into `t`'s frame: [`Adjacency`]).
//!
//! Stored as four `u32` and four one-byte offset codes per tetrahedron (20 bytes instead of the 32 of
//! four `(u32, [i8; 3])`: at 10^5 nodes 72 bytes per node less for each of the two lists). A code names
//! an offset whose components are each in `-2..=2` (125 codes: in a normalised tetrahedron, and
//! between two of them, that is every offset but in the smallest boxes); any other offset is kept
//! exactly in a side table under the code 255, so there is no range limit and no error path.
//! Reads and writes go through [`Quads::get`], [`Quads::set`] and the whole-row forms.

use super::fxhash::FxHashMap;
use super::Offset;

/// The tetrahedra's neighbours.
pub type Adjacency = Quads;

/// One neighbour entry: the tetrahedron across the face and the shift into this one's frame.
pub type Neighbour = (u32, Offset);

/// The code of a shift kept in the side table.
const WIDE: u8 = 255;

/// The shift of each code below 125 (the table has an entry for every byte, so that a lookup needs no
/// bounds check; the codes from 125 on are not used but for [`WIDE`], which is looked up elsewhere).
const DECODE: [Offset; 256] = {
    let mut t = [[0i8; 3]; 256];
    let mut c = 0;
    while c < 125 {
        t[c] = [
            (c / 25) as i8 - 2,
            ((c / 5) % 5) as i8 - 2,
            (c % 5) as i8 - 2,
        ];
        c += 1;
    }
    t
};

/// The code of `s`, if its components are all in `-2..=2`.
#[inline]
fn encode(s: Offset) -> Option<u8> {
    if s.iter().all(|&x| (-2..=2).contains(&x)) {
        let [a, b, c] = s.map(|x| (x + 2) as u8);
        Some(a * 25 + b * 5 + c)
    } else {
        None
    }
}

/// Four `(u32, offset)` entries per tetrahedron, compactly: its vertices (images) or its neighbours
/// (see the module doc).
#[derive(Clone, Debug, Default)]
pub struct Quads {
    tet: Vec<[u32; 4]>,
    code: Vec<[u8; 4]>,
    wide: FxHashMap<(u32, u8), Offset>,
}

impl PartialEq for Quads {
    fn eq(&self, other: &Self) -> bool {
        self.len() == other.len() && self.rows().eq(other.rows())
    }
}

impl FromIterator<[Neighbour; 4]> for Quads {
    fn from_iter<I: IntoIterator<Item = [Neighbour; 4]>>(rows: I) -> Quads {
        Quads::from_rows(rows)
    }
}

/// A list of tetrahedra read by row: [`Quads`] or a `Vec` of rows.
pub trait Rows {
    /// The number of rows.
    fn count(&self) -> usize;
    /// Row `t`.
    fn at(&self, t: usize) -> [Neighbour; 4];
}

impl Rows for Quads {
    fn count(&self) -> usize {
        self.len()
    }
    fn at(&self, t: usize) -> [Neighbour; 4] {
        self.row(t)
    }
}

impl Rows for Vec<[Neighbour; 4]> {
    fn count(&self) -> usize {
        self.len()
    }
    fn at(&self, t: usize) -> [Neighbour; 4] {
        self[t]
    }
}

impl<'a> IntoIterator for &'a Quads {
    type Item = [Neighbour; 4];
    type IntoIter = RowsIter<'a>;
    fn into_iter(self) -> RowsIter<'a> {
        self.rows()
    }
}

/// The rows of a [`Quads`], in order.
#[derive(Clone, Debug)]
pub struct RowsIter<'a> {
    q: &'a Quads,
    t: usize,
}

impl Iterator for RowsIter<'_> {
    type Item = [Neighbour; 4];
    #[inline]
    fn next(&mut self) -> Option<[Neighbour; 4]> {
        let r = self.q.get_row(self.t)?;
        self.t += 1;
        Some(r)
    }
    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.q.len().saturating_sub(self.t);
        (left, Some(left))
    }
}

impl ExactSizeIterator for RowsIter<'_> {}

impl Quads {
    /// Records the heap arrays (see [`crate::memory`]).
    pub(crate) fn heap(&self, p: &mut crate::memory::HeapParts) {
        p.vec("nodes", &self.tet);
        p.vec("codes", &self.code);
        p.bytes(
            "wide",
            self.wide.capacity() * (std::mem::size_of::<((u32, u8), Offset)>() + 1),
        );
    }

    /// The rows `rows`, in order.
    pub fn from_rows(rows: impl IntoIterator<Item = [Neighbour; 4]>) -> Quads {
        let rows = rows.into_iter();
        let mut a = Quads::default();
        a.tet.reserve_exact(rows.size_hint().0);
        a.code.reserve_exact(rows.size_hint().0);
        for r in rows {
            a.push(r);
        }
        a
    }

    /// `len` rows of four copies of `entry` (the construction's unset adjacency), without encoding
    /// each entry.
    pub fn filled(len: usize, entry: Neighbour) -> Quads {
        let mut a = Quads {
            tet: vec![[entry.0; 4]; len],
            code: Vec::new(),
            wide: FxHashMap::default(),
        };
        match encode(entry.1) {
            Some(c) => a.code = vec![[c; 4]; len],
            None => {
                a.code = vec![[WIDE; 4]; len];
                for t in 0..len {
                    for k in 0..4 {
                        a.wide.insert((t as u32, k as u8), entry.1);
                    }
                }
            }
        }
        a
    }

    /// Swaps entries `j` and `k` of row `t` (the construction's change of vertex order).
    pub fn swap_entries(&mut self, t: usize, j: usize, k: usize) {
        let (ej, ek) = (self.get(t, j), self.get(t, k));
        if self.code[t][j] == WIDE || self.code[t][k] == WIDE {
            self.set(t, j, ek);
            self.set(t, k, ej);
        } else {
            self.tet[t].swap(j, k);
            self.code[t].swap(j, k);
        }
    }

    /// The number of tetrahedra.
    #[inline]
    pub fn len(&self) -> usize {
        self.tet.len()
    }

    /// Whether there is none.
    pub fn is_empty(&self) -> bool {
        self.tet.is_empty()
    }

    /// The face `j` of `u` whose entry is `(t, s)` (the first one), or `None` (also when `u` is beyond
    /// the list): `(0..4).find(|&j| get(u, j) == (t, s))`, with the tetrahedra compared first and a
    /// shift decoded only where the tetrahedron matches (on the checks' and renewals' paths every face
    /// is looked up from its other side so).
    ///
    /// A loop, not `find`: with `(0..4).find(..)` the fixed migration's 300 steps from 12 h took 2.9%
    /// more instructions (2,279 M against 2,214 M, callgrind, session 19).
    #[inline(always)]
    #[allow(clippy::manual_find)]
    pub fn back_face(&self, u: usize, t: u32, s: Offset) -> Option<usize> {
        let (n, c) = (self.tet.get(u)?, self.code[u]);
        for j in 0..4 {
            if n[j] == t && self.decode(u, j, c[j]) == s {
                return Some(j);
            }
        }
        None
    }

    /// The entry `(u, s)` of face `k` of `t` and [`Quads::back_face`]`(u, t, -s)`, the face of `u`
    /// back to `t`. For a coded `s` the reverse's code is `124 - code` (each base-5 digit `x + 2`
    /// becomes `2 - x`), so the faces of `u` are matched by their codes, without decoding: the same
    /// face, since a code names one offset and an offset with a code is never kept under [`WIDE`]
    /// ([`Quads::set_shift`]).
    #[inline(always)]
    pub fn with_back_face(&self, t: usize, k: usize) -> (Neighbour, Option<usize>) {
        let (u, c) = (self.tet[t][k], self.code[t][k]);
        if c == WIDE {
            let s = self.decode(t, k, c);
            return (
                (u, s),
                self.back_face(u as usize, t as u32, [-s[0], -s[1], -s[2]]),
            );
        }
        let (back, s) = (124 - c, DECODE[c as usize]);
        if let (Some(n), Some(cu)) = (self.tet.get(u as usize), self.code.get(u as usize)) {
            for j in 0..4 {
                if n[j] == t as u32 && cu[j] == back {
                    return ((u, s), Some(j));
                }
            }
        }
        ((u, s), None)
    }

    /// The neighbour across face `k` of `t`.
    #[inline(always)]
    pub fn get(&self, t: usize, k: usize) -> Neighbour {
        (self.tet[t][k], self.shift(t, k))
    }

    /// The tetrahedron across face `k` of `t`.
    #[inline(always)]
    pub fn tet(&self, t: usize, k: usize) -> u32 {
        self.tet[t][k]
    }

    /// The four neighbour tetrahedra of `t`.
    #[inline(always)]
    pub fn tets(&self, t: usize) -> [u32; 4] {
        self.tet[t]
    }

    /// The shift across face `k` of `t`.
    #[inline(always)]
    pub fn shift(&self, t: usize, k: usize) -> Offset {
        self.decode(t, k, self.code[t][k])
    }

    #[inline(always)]
    fn decode(&self, t: usize, k: usize, c: u8) -> Offset {
        if c == WIDE {
            self.wide
                .get(&(t as u32, k as u8))
                .copied()
                .unwrap_or([0; 3])
        } else {
            DECODE[c as usize]
        }
    }

    /// The four neighbours of `t`.
    #[inline(always)]
    pub fn row(&self, t: usize) -> [Neighbour; 4] {
        let (n, c) = (self.tet[t], self.code[t]);
        // Written out, not `[0, 1, 2, 3].map(..)`: in the checks' and renewals' loops that map was a
        // call out of line (callgrind, the fixed migration).
        if c.contains(&WIDE) {
            let e = |k: usize| (n[k], self.decode(t, k, c[k]));
            [e(0), e(1), e(2), e(3)]
        } else {
            let e = |k: usize| (n[k], DECODE[c[k] as usize]);
            [e(0), e(1), e(2), e(3)]
        }
    }

    /// The row of `t`, or `None` beyond the list.
    #[inline(always)]
    pub fn get_row(&self, t: usize) -> Option<[Neighbour; 4]> {
        (t < self.len()).then(|| self.row(t))
    }

    /// The first entries (nodes, or neighbour tetrahedra) of every row, in order, without decoding
    /// the offsets (for the readers that need the nodes only).
    pub fn nodes(&self) -> impl Iterator<Item = [u32; 4]> + '_ {
        self.tet.iter().copied()
    }

    /// Every row, in order.
    pub fn rows(&self) -> RowsIter<'_> {
        RowsIter { q: self, t: 0 }
    }

    /// Every row, in order (as [`Quads::rows`]).
    pub fn iter(&self) -> RowsIter<'_> {
        self.rows()
    }

    /// The rows as a list.
    pub fn to_vec(&self) -> Vec<[Neighbour; 4]> {
        self.rows().collect()
    }

    /// Sets the neighbour across face `k` of `t`.
    #[inline]
    pub fn set(&mut self, t: usize, k: usize, (u, s): Neighbour) {
        self.tet[t][k] = u;
        self.set_shift(t, k, s);
    }

    /// Sets the tetrahedron across face `k` of `t`, keeping the shift.
    #[inline]
    pub fn set_tet(&mut self, t: usize, k: usize, u: u32) {
        self.tet[t][k] = u;
    }

    /// Sets the shift across face `k` of `t`, keeping the tetrahedron.
    #[inline]
    pub fn set_shift(&mut self, t: usize, k: usize, s: Offset) {
        let key = (t as u32, k as u8);
        if self.code[t][k] == WIDE {
            self.wide.remove(&key);
        }
        self.code[t][k] = match encode(s) {
            Some(c) => c,
            None => {
                self.wide.insert(key, s);
                WIDE
            }
        };
    }

    /// Sets the four neighbours of `t`.
    #[inline]
    pub fn set_row(&mut self, t: usize, row: [Neighbour; 4]) {
        for (k, x) in row.into_iter().enumerate() {
            self.set(t, k, x);
        }
    }

    /// Appends a tetrahedron's row.
    pub fn push(&mut self, row: [Neighbour; 4]) {
        // Grown by an eighth, not doubled: a flip that adds a tetrahedron to a full list left room
        // for as many again (at 10^6 nodes 96 + 24 bytes per node for each of the two lists).
        crate::memory::grow_if_full(&mut self.tet, 8, 16);
        crate::memory::grow_if_full(&mut self.code, 8, 16);
        self.tet.push([0; 4]);
        self.code.push([0; 4]);
        self.set_row(self.len() - 1, row);
    }

    /// Removes the last row.
    pub fn pop(&mut self) {
        self.truncate(self.len().saturating_sub(1));
    }

    /// Keeps the first `len` rows.
    pub fn truncate(&mut self, len: usize) {
        if len >= self.len() {
            return;
        }
        if !self.wide.is_empty() {
            self.wide.retain(|&(t, _), _| (t as usize) < len);
        }
        self.tet.truncate(len);
        self.code.truncate(len);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every shift round-trips, coded or wide, through sets, row moves, truncation and pops.
    #[test]
    fn shifts_of_any_size_are_kept_exactly() {
        let shifts: Vec<Offset> = (-3..=3)
            .flat_map(|a| (-3..=3).flat_map(move |b| (-3..=3).map(move |c| [a, b, c])))
            .chain([[63, -63, 1], [-128, 127, 0]])
            .collect();
        let mut a = Adjacency::default();
        let mut want: Vec<[Neighbour; 4]> = Vec::new();
        for (i, s) in shifts.iter().enumerate() {
            let row = [0, 1, 2, 3].map(|k| ((i * 4 + k) as u32, shifts[(i + k) % shifts.len()]));
            a.push(row);
            want.push(row);
            assert_eq!(a.get(i, 0), (4 * i as u32, *s));
        }
        assert!(a.rows().eq(want.iter().copied()));
        // Overwrite wide with coded and coded with wide, move a row, shorten.
        a.set(0, 0, (9, [0, 0, 0]));
        want[0][0] = (9, [0, 0, 0]);
        a.set_shift(1, 2, [-100, 5, 5]);
        want[1][2].1 = [-100, 5, 5];
        a.set_tet(1, 2, 77);
        want[1][2].0 = 77;
        let last = want.len() - 1;
        a.set_row(2, a.row(last));
        want[2] = want[last];
        a.pop();
        want.pop();
        assert!(a.rows().eq(want.iter().copied()));
        a.truncate(40);
        want.truncate(40);
        assert!(a.rows().eq(want.iter().copied()));
        assert!(a.wide.keys().all(|&(t, _)| (t as usize) < 40));
        assert_eq!(a, Adjacency::from_rows(want.iter().copied()));
        assert_eq!(a.get_row(40), None);
        // Swapping two entries of each row, coded and wide alike, is the row with the two swapped.
        for (t, w) in want.iter_mut().enumerate() {
            a.swap_entries(t, 0, 1);
            w.swap(0, 1);
            a.swap_entries(t, 3, 1);
            w.swap(3, 1);
        }
        assert!(a.rows().eq(want.iter().copied()));
        assert!(
            a.wide.len()
                == want
                    .iter()
                    .flatten()
                    .filter(|e| encode(e.1).is_none())
                    .count()
        );
    }

    /// `with_back_face` is `get` and `back_face` of the reversed shift, on rows whose entries name a
    /// few tetrahedra with coded and wide shifts (each other's reverses, or not), several faces
    /// matching or none.
    #[test]
    fn back_faces_by_code_equal_back_faces_by_shift() {
        let shifts: [Offset; 8] = [
            [0, 0, 0],
            [1, 0, -1],
            [-1, 0, 1],
            [2, -2, 2],
            [-2, 2, -2],
            [3, 0, 0],
            [-3, 0, 0],
            [0, 1, 0],
        ];
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut next = |m: u64| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x % m
        };
        let n = 6;
        let mut a = Adjacency::default();
        for _ in 0..n {
            let row = [0; 4].map(|_| (next(n as u64 + 1) as u32, shifts[next(8) as usize]));
            a.push(row);
        }
        let mut found = 0;
        for _ in 0..2000 {
            let (t, k) = (next(n as u64) as usize, next(4) as usize);
            let (u, s) = a.get(t, k);
            let want = a.back_face(u as usize, t as u32, [-s[0], -s[1], -s[2]]);
            found += usize::from(want.is_some());
            assert_eq!(a.with_back_face(t, k), ((u, s), want), "{t} {k}");
            // Rewrite an entry at random for the next round.
            let (v, j) = (next(n as u64) as usize, next(4) as usize);
            a.set(v, j, (next(n as u64 + 1) as u32, shifts[next(8) as usize]));
        }
        assert!(found > 50, "{found}");
    }

    /// `filled` equals the same rows pushed one by one, for a coded and for a wide entry.
    #[test]
    fn filled_rows_equal_pushed_rows() {
        for entry in [(u32::MAX, [0, 0, 0]), (7, [1, -2, 2]), (3, [40, 0, -9])] {
            let f = Quads::filled(5, entry);
            let p = Quads::from_rows(std::iter::repeat([entry; 4]).take(5));
            assert_eq!(f, p);
            assert_eq!(f.wide.len(), p.wide.len());
            assert!(f.rows().all(|r| r == [entry; 4]));
        }
    }
}
