//! A uniform grid over the base positions, to find the images of points near a sphere.

use super::predicates::{narrow_offset, Frame, Image};
use crate::geometry::Vec3;

/// The uniform grid over the base positions.
pub(crate) struct Grid {
    lo: [f64; 3],
    cell: [f64; 3],
    dims: [usize; 3],
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Grid {
    pub(crate) fn new(points: &[Vec3]) -> Grid {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let ext = [0, 1, 2].map(|k| (hi[k] - lo[k]).max(1e-300));
        let vol: f64 = ext.iter().product();
        let h = (vol / points.len() as f64).cbrt();
        let dims = [0, 1, 2].map(|k| ((ext[k] / h).ceil() as usize).clamp(1, 256));
        let cell = [0, 1, 2].map(|k| ext[k] / dims[k] as f64);
        let ncell = dims[0] * dims[1] * dims[2];
        let mut count = vec![0u32; ncell + 1];
        let idx: Vec<usize> = points
            .iter()
            .map(|p| {
                let c = [0, 1, 2].map(|k| (((p[k] - lo[k]) / cell[k]) as usize).min(dims[k] - 1));
                (c[2] * dims[1] + c[1]) * dims[0] + c[0]
            })
            .collect();
        for &c in &idx {
            count[c + 1] += 1;
        }
        for c in 0..ncell {
            count[c + 1] += count[c];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; points.len()];
        for (i, &c) in idx.iter().enumerate() {
            items[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        Grid {
            lo,
            cell,
            dims,
            start: count,
            items,
        }
    }

    /// Cell index range along axis `k` covering `[a, b]`, or None if it misses the grid.
    pub(crate) fn range(&self, k: usize, a: f64, b: f64) -> Option<(usize, usize)> {
        let top = self.lo[k] + self.cell[k] * self.dims[k] as f64;
        if b < self.lo[k] || a > top {
            return None;
        }
        let i0 = ((a - self.lo[k]) / self.cell[k]).floor().max(0.0) as usize;
        let i1 =
            (((b - self.lo[k]) / self.cell[k]).floor().max(0.0) as usize).min(self.dims[k] - 1);
        Some((i0.min(self.dims[k] - 1), i1))
    }
}

impl Grid {
    /// Calls `visit` on every image `(node, offset)` whose position lies within distance `rr` of `c`
    /// (in floating point; callers pad `rr` for rounding), over every image offset whose translate of
    /// the ball meets the points' bounding box. Stops at the first error; `too_far(offset)` is the
    /// error for an image whose offset does not fit an [`Image`] (a ball over a hundred periods wide).
    pub(crate) fn for_each_near<E>(
        &self,
        f: &Frame,
        c: [f64; 3],
        rr: f64,
        mut visit: impl FnMut(Image) -> Result<(), E>,
        too_far: impl Fn([i32; 3]) -> E,
    ) -> Result<(), E> {
        // Offsets whose translate of the ball meets the grid: z first, then x and y for that z (a z
        // period also shears x and y).
        let span = |k: usize, ck: f64, l: f64| {
            let top = self.lo[k] + self.cell[k] * self.dims[k] as f64;
            (
                ((ck - rr - top) / l).floor() as i32,
                ((ck + rr - self.lo[k]) / l).ceil() as i32,
            )
        };
        let zr = span(2, c[2], f.len[2]);
        for oz in zr.0..=zr.1 {
            let cz = [0, 1].map(|k| c[k] - oz as f64 * f.shear[k]);
            let xr = span(0, cz[0], f.len[0]);
            let yr = span(1, cz[1], f.len[1]);
            for ox in xr.0..=xr.1 {
                for oy in yr.0..=yr.1 {
                    let o = [ox, oy, oz];
                    let t = f.translation(o);
                    let cs = [c[0] - t[0], c[1] - t[1], c[2] - t[2]];
                    let Some(rx) = self.range(0, cs[0] - rr, cs[0] + rr) else {
                        continue;
                    };
                    let Some(ry) = self.range(1, cs[1] - rr, cs[1] + rr) else {
                        continue;
                    };
                    let Some(rz) = self.range(2, cs[2] - rr, cs[2] + rr) else {
                        continue;
                    };
                    for iz in rz.0..=rz.1 {
                        for iy in ry.0..=ry.1 {
                            for ix in rx.0..=rx.1 {
                                let cell = (iz * self.dims[1] + iy) * self.dims[0] + ix;
                                for &q in &self.items
                                    [self.start[cell] as usize..self.start[cell + 1] as usize]
                                {
                                    let p = f.base[q as usize];
                                    let d2: f64 = (0..3).map(|k| (p[k] - cs[k]).powi(2)).sum();
                                    if d2 <= rr * rr {
                                        visit((q, narrow_offset(o).ok_or_else(|| too_far(o))?))?;
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        Ok(())
    }
}
