//! Bowyer–Watson insertion of a finite point cloud (periodic images, see `build.rs`) into a bounding
//! super-tetrahedron, with exact perturbed predicates, in Hilbert-curve order.
//!
//! Topology only: tetrahedra are four cloud indices with `orient3d > 0` (robust's sign convention) and
//! the neighbour across the face opposite each vertex. The geometry comes from `predicates::Frame`.

use super::fxhash::FxHashMap;
use super::predicates::{Frame, Image};

pub(crate) const NONE: u32 = u32::MAX;

/// A triangulation of cloud points (indices into `points`).
pub struct CloudTriangulation {
    pub points: Vec<Image>,
    pub verts: Vec<[u32; 4]>,
    pub nbr: Vec<[u32; 4]>,
    pub alive: Vec<bool>,
    free: Vec<u32>,
    stamp: Vec<u32>,
    epoch: u32,
    last: u32,
    rng: u64,
}

/// The 3D Hilbert index of a point on a `2^bits` grid (Skilling's transpose algorithm).
pub fn hilbert_index(mut x: [u32; 3], bits: u32) -> u64 {
    let m = 1u32 << (bits - 1);
    let mut q = m;
    while q > 1 {
        let p = q - 1;
        for i in 0..3 {
            if x[i] & q != 0 {
                x[0] ^= p;
            } else {
                let t = (x[0] ^ x[i]) & p;
                x[0] ^= t;
                x[i] ^= t;
            }
        }
        q >>= 1;
    }
    for i in 1..3 {
        x[i] ^= x[i - 1];
    }
    let mut t = 0;
    q = m;
    while q > 1 {
        if x[2] & q != 0 {
            t ^= q - 1;
        }
        q >>= 1;
    }
    for xi in x.iter_mut() {
        *xi ^= t;
    }
    let mut h = 0u64;
    for b in (0..bits).rev() {
        for xi in x {
            h = (h << 1) | ((xi >> b) & 1) as u64;
        }
    }
    h
}

impl CloudTriangulation {
    /// Starts from the super-tetrahedron formed by the last four entries of `points`, which must enclose
    /// every other point strictly and be positively oriented in that order.
    pub fn new(points: Vec<Image>) -> Self {
        let n = points.len() as u32;
        let s = [n - 4, n - 3, n - 2, n - 1];
        CloudTriangulation {
            points,
            verts: vec![s],
            nbr: vec![[NONE; 4]],
            alive: vec![true],
            free: Vec::new(),
            stamp: vec![0],
            epoch: 0,
            last: 0,
            rng: 0x9E37_79B9_7F4A_7C15,
        }
    }

    #[inline]
    fn img(&self, v: u32) -> Image {
        self.points[v as usize]
    }

    #[inline]
    fn next_rand(&mut self) -> u64 {
        // xorshift64*
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Orientation of tetrahedron `t` with vertex `k` replaced by point `p`.
    #[inline]
    fn orient_replaced(&self, f: &Frame, t: u32, k: usize, p: u32) -> i32 {
        let v = self.verts[t as usize];
        let mut q = v.map(|x| self.img(x));
        q[k] = self.img(p);
        f.orient3d(q)
    }

    /// A tetrahedron whose closure contains point `p` (stochastic visibility walk from the last
    /// created tetrahedron; exhaustive search if the walk ever runs too long).
    fn locate(&mut self, f: &Frame, p: u32) -> Option<u32> {
        let mut t = self.last;
        if !self.alive[t as usize] {
            t = self.alive.iter().position(|&a| a)? as u32;
        }
        let cap = 4 * self.verts.len() + 1000;
        'walk: for _ in 0..cap {
            let start = (self.next_rand() % 4) as usize;
            for j in 0..4 {
                let k = (start + j) % 4;
                if self.orient_replaced(f, t, k, p) < 0 {
                    let nb = self.nbr[t as usize][k];
                    if nb == NONE {
                        return None; // outside the super-tetrahedron: cannot happen for a valid cloud
                    }
                    t = nb;
                    continue 'walk;
                }
            }
            return Some(t);
        }
        (0..self.verts.len() as u32).find(|&t| {
            self.alive[t as usize] && (0..4).all(|k| self.orient_replaced(f, t, k, p) >= 0)
        })
    }

    fn new_tet(&mut self, v: [u32; 4], n: [u32; 4]) -> u32 {
        if let Some(t) = self.free.pop() {
            self.verts[t as usize] = v;
            self.nbr[t as usize] = n;
            self.alive[t as usize] = true;
            t
        } else {
            self.verts.push(v);
            self.nbr.push(n);
            self.alive.push(true);
            self.stamp.push(0);
            (self.verts.len() - 1) as u32
        }
    }

    /// Inserts point `p` (an index into `points`). Returns false if it could not be located (or the
    /// structure is inconsistent, which would be a bug).
    pub fn insert(
        &mut self,
        f: &Frame,
        p: u32,
        cavity: &mut Vec<u32>,
        boundary: &mut Vec<(u32, usize, u32)>,
        links: &mut FxHashMap<(u32, u32), (u32, usize)>,
    ) -> bool {
        let Some(t0) = self.locate(f, p) else {
            return false;
        };
        // Stamps: epoch = in the cavity, epoch + 1 = tested and outside.
        self.epoch = self.epoch.wrapping_add(2);
        if self.epoch < 2 {
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.epoch = 2;
        }
        let (inside, outside) = (self.epoch, self.epoch + 1);
        cavity.clear();
        boundary.clear();
        cavity.push(t0);
        self.stamp[t0 as usize] = inside;
        let pi = self.img(p);
        let mut i = 0;
        while i < cavity.len() {
            let t = cavity[i];
            i += 1;
            for k in 0..4 {
                let nb = self.nbr[t as usize][k];
                if nb == NONE {
                    boundary.push((t, k, nb));
                    continue;
                }
                let s = self.stamp[nb as usize];
                if s == inside {
                    continue;
                }
                if s == outside {
                    boundary.push((t, k, nb));
                    continue;
                }
                let v = self.verts[nb as usize].map(|x| self.img(x));
                if f.insphere_sos([v[0], v[1], v[2], v[3], pi]) > 0 {
                    self.stamp[nb as usize] = inside;
                    cavity.push(nb);
                } else {
                    self.stamp[nb as usize] = outside;
                    boundary.push((t, k, nb));
                }
            }
        }
        links.clear();
        let mut first_new = NONE;
        for &(t, k, nb) in boundary.iter() {
            let mut v = self.verts[t as usize];
            v[k] = p;
            let mut n = [NONE; 4];
            n[k] = nb;
            let nt = self.new_tet(v, n);
            self.stamp[nt as usize] = 0;
            if first_new == NONE {
                first_new = nt;
            }
            if nb != NONE {
                // Adjacency is symmetric; if it were not, the cloud is unusable (the build fails).
                let Some(slot) = self.nbr[nb as usize].iter().position(|&x| x == t) else {
                    return false;
                };
                self.nbr[nb as usize][slot] = nt;
            }
            for j in 0..4 {
                if j == k {
                    continue;
                }
                // The face opposite v[j] of the new tetrahedron contains p and the edge (a, b).
                let mut e = [0u32; 2];
                let mut c = 0;
                for (m, &vm) in v.iter().enumerate() {
                    if m != j && m != k {
                        e[c] = vm;
                        c += 1;
                    }
                }
                let key = if e[0] < e[1] {
                    (e[0], e[1])
                } else {
                    (e[1], e[0])
                };
                if let Some((ot, oj)) = links.remove(&key) {
                    self.nbr[nt as usize][j] = ot;
                    self.nbr[ot as usize][oj] = nt;
                } else {
                    links.insert(key, (nt, j));
                }
            }
        }
        debug_assert!(links.is_empty(), "cavity boundary is a closed surface");
        for &t in cavity.iter() {
            self.alive[t as usize] = false;
            self.free.push(t);
        }
        self.last = first_new;
        true
    }
}
