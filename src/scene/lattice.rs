//! The `[Nx, Ny, Nz, Ng]` initial lattice of MODEL.md.
//!
//! Layers `k = 0 .. Nz + 2 Ng` from the bottom: `Ng` ghost layers, `Nz - 1` stromal layers, one epithelial
//! layer, `Ng` ghost layers. Node `(i, j, k)` sits at
//! `x = i + ((j mod 2) + (k mod 2)) / 2`, `y = j sqrt(3)/2`, `z = k dz`, wrapped into the box
//! `[0, Nx) x [0, (sqrt 3 / 2) Ny)`, with `dz = 0.738431690356779`, the root of
//! `1/sqrt(1/4 + d^2) + 1/sqrt(3/4 + d^2) = 2`, at which unit-rest-length springs to the layers above and
//! below balance (the published code's stacking: layers shifted by half a cell in x).
//! Node order is `k` slowest, then `j`, then `i`; ids equal the initial indices.

use rand::Rng;

use crate::error::{Error, Result};
use crate::geometry::{PeriodicBox, Vec3};
use crate::params::Params;
use crate::tissue::{Kind, Tissue};

/// Layer spacing of the published stacking: the root of `1/sqrt(1/4 + d^2) + 1/sqrt(3/4 + d^2) = 2`.
pub const LATTICE_DZ: f64 = 0.738431690356779;

/// `sqrt(3)/2`, the row spacing of the hexagonal layer.
pub const ROW: f64 = 0.866_025_403_784_438_6;

/// The lattice's size.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LatticeSize {
    pub nx: u32,
    pub ny: u32,
    pub nz: u32,
    pub ng: u32,
}

impl LatticeSize {
    /// Checks the size rules: `Nx, Ny > 0`, `Ny` even (rows alternate and must tile), `Nz >= 2`
    /// (at least one stromal layer below the epithelium), and a node count that fits in `u32`.
    pub fn validate(&self) -> Result<()> {
        if self.nx == 0 {
            return Err(Error::invalid(
                "`nx` = 0: the lattice needs at least one column",
            ));
        }
        if self.ny == 0 || self.ny % 2 != 0 {
            return Err(Error::invalid(format!(
                "`ny` = {} must be even and > 0 (alternate rows are shifted by half a cell, so an odd count does not tile periodically)",
                self.ny
            )));
        }
        if self.nz < 2 {
            return Err(Error::invalid(format!(
                "`nz` = {} must be >= 2 (Nz - 1 stromal layers under one epithelial layer)",
                self.nz
            )));
        }
        let n = self.node_count();
        if n > u32::MAX as u64 {
            return Err(Error::invalid(format!(
                "lattice [{}, {}, {}, {}] has {n} nodes, more than 2^32 - 1",
                self.nx, self.ny, self.nz, self.ng
            )));
        }
        Ok(())
    }

    /// `(Nz + 2 Ng) Nx Ny`.
    pub fn node_count(&self) -> u64 {
        (self.nz as u64 + 2 * self.ng as u64) * self.nx as u64 * self.ny as u64
    }

    /// The periodic box `Nx` by `(sqrt 3 / 2) Ny`.
    pub fn periodic_box(&self) -> PeriodicBox {
        PeriodicBox::new(self.nx as f64, ROW * self.ny as f64)
    }

    /// Kind of layer `k` (counted from the bottom).
    pub fn layer_kind(&self, k: u32) -> Kind {
        if k < self.ng || k >= self.ng + self.nz {
            Kind::Ghost
        } else if k == self.ng + self.nz - 1 {
            Kind::Epithelial
        } else {
            Kind::Stromal
        }
    }
}

/// The exact lattice positions and kinds (no perturbation), wrapped into the box.
pub fn lattice_nodes(size: &LatticeSize) -> Result<(Vec<Vec3>, Vec<Kind>, PeriodicBox)> {
    size.validate()?;
    let bbox = size.periodic_box();
    let n = size.node_count() as usize;
    let mut pos = Vec::with_capacity(n);
    let mut kind = Vec::with_capacity(n);
    for k in 0..size.nz + 2 * size.ng {
        let kk = size.layer_kind(k);
        for j in 0..size.ny {
            for i in 0..size.nx {
                let x = i as f64 + 0.5 * ((j % 2) + (k % 2)) as f64;
                let p = [x, j as f64 * ROW, k as f64 * LATTICE_DZ];
                pos.push(bbox.wrap(p).0);
                kind.push(kk);
            }
        }
    }
    Ok((pos, kind, bbox))
}

/// Checks a perturbation amplitude vector: each finite and `>= 0`.
pub fn check_perturbation(perturb: [f64; 3]) -> Result<()> {
    for (d, &a) in perturb.iter().enumerate() {
        if !(a.is_finite() && a >= 0.0) {
            return Err(Error::invalid(format!(
                "`perturb[{d}]` = {a} must be finite and >= 0"
            )));
        }
    }
    Ok(())
}

/// Displaced coordinates smaller than this in magnitude are set to 0: the triangulation's exact predicates
/// refuse non-zero coordinates below 2^-150 (about 7e-46), and a tiny amplitude (`perturb` = 5e-324 is
/// valid) would otherwise make a valid lattice a geometry error (found by the `set_positions` fuzzer).
const FLUSH_TO_ZERO: f64 = 1e-40;

/// The lattice tissue: every coordinate of every node (ghosts included) displaced by `U(-a_d, a_d)` on axis
/// `d`, drawn from the tissue's stream in node order (x, y, z per node), flushed to 0 below 1e-40 in
/// magnitude, then wrapped.
pub fn new_lattice(
    size: LatticeSize,
    perturb: [f64; 3],
    params: Params,
    seed: u64,
) -> Result<Tissue> {
    check_perturbation(perturb)?;
    params.validate()?;
    let (mut pos, kind, bbox) = lattice_nodes(&size)?;
    let mut t = Tissue::new(pos.clone(), kind, bbox, params, seed)?;
    if perturb.iter().any(|&a| a > 0.0) {
        let rng = t.rng_mut();
        for p in pos.iter_mut() {
            for d in 0..3 {
                if perturb[d] > 0.0 {
                    p[d] += rng.random_range(-perturb[d]..perturb[d]);
                    if p[d].abs() < FLUSH_TO_ZERO {
                        p[d] = 0.0;
                    }
                }
            }
            *p = bbox.wrap(*p).0;
        }
        t.set_positions(&pos)?;
    }
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiny_perturbations_give_a_valid_lattice() {
        // The nodes at x = 0 (and z = 0) would land on subnormal coordinates the triangulation refuses.
        for a in [5e-324, 1e-300, 1e-45] {
            let t = new_lattice(
                LatticeSize {
                    nx: 4,
                    ny: 4,
                    nz: 2,
                    ng: 1,
                },
                [a; 3],
                Params::default(),
                5,
            )
            .unwrap();
            assert!(t
                .positions()
                .iter()
                .flatten()
                .all(|c| *c == 0.0 || c.abs() >= FLUSH_TO_ZERO));
            crate::model::Model::new(t).unwrap_or_else(|e| panic!("perturb {a}: {e}"));
        }
    }

    #[test]
    fn dz_is_the_root() {
        let d = LATTICE_DZ;
        let f = 1.0 / (0.25 + d * d).sqrt() + 1.0 / (0.75 + d * d).sqrt() - 2.0;
        assert!(f.abs() < 1e-14, "{f}");
    }

    #[test]
    fn paper_lattice_counts() {
        let t = new_lattice(
            LatticeSize {
                nx: 8,
                ny: 10,
                nz: 2,
                ng: 1,
            },
            [0.0; 3],
            Params::default(),
            1,
        )
        .unwrap();
        assert_eq!(t.len(), 320);
        assert_eq!(t.count_by_kind(), [160, 80, 80]);
        let b = t.periodic_box();
        assert_eq!(b.lx, 8.0);
        assert!((b.ly - 10.0 * 3f64.sqrt() / 2.0).abs() < 1e-14);
        assert!(t.positions().iter().all(|p| b.contains(*p)));
    }

    #[test]
    fn in_plane_neighbours_at_unit_distance() {
        let size = LatticeSize {
            nx: 6,
            ny: 4,
            nz: 2,
            ng: 1,
        };
        let (pos, _, b) = lattice_nodes(&size).unwrap();
        // Every node has exactly 6 nodes of its own layer at distance 1 (minimum image).
        let per_layer = (size.nx * size.ny) as usize;
        for (i, p) in pos.iter().enumerate() {
            let layer = i / per_layer;
            let near = pos
                .iter()
                .enumerate()
                .filter(|(j, q)| {
                    *j / per_layer == layer && *j != i && {
                        let d = b.min_image(*p, **q);
                        ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() - 1.0).abs() < 1e-12
                    }
                })
                .count();
            assert_eq!(near, 6, "node {i}");
        }
    }

    #[test]
    fn perturbation_is_seeded_and_bounded() {
        let s = LatticeSize {
            nx: 8,
            ny: 10,
            nz: 2,
            ng: 1,
        };
        let a = new_lattice(s, [0.25; 3], Params::default(), 42).unwrap();
        let b = new_lattice(s, [0.25; 3], Params::default(), 42).unwrap();
        let c = new_lattice(s, [0.25; 3], Params::default(), 43).unwrap();
        assert_eq!(a.positions(), b.positions());
        assert_ne!(a.positions(), c.positions());
        let (exact, _, bx) = lattice_nodes(&s).unwrap();
        for (p, q) in a.positions().iter().zip(&exact) {
            let d = bx.min_image(*q, *p);
            assert!(d.iter().all(|v| v.abs() <= 0.25), "{d:?}");
        }
    }

    #[test]
    fn bad_sizes_are_refused() {
        let p = Params::default();
        for (s, word) in [
            (
                LatticeSize {
                    nx: 8,
                    ny: 9,
                    nz: 2,
                    ng: 1,
                },
                "ny",
            ),
            (
                LatticeSize {
                    nx: 0,
                    ny: 10,
                    nz: 2,
                    ng: 1,
                },
                "nx",
            ),
            (
                LatticeSize {
                    nx: 8,
                    ny: 10,
                    nz: 1,
                    ng: 1,
                },
                "nz",
            ),
        ] {
            let e = new_lattice(s, [0.0; 3], p, 0).unwrap_err().to_string();
            assert!(e.contains(word), "{e}");
        }
        let e = new_lattice(
            LatticeSize {
                nx: 8,
                ny: 10,
                nz: 2,
                ng: 1,
            },
            [0.0, -0.1, 0.0],
            p,
            0,
        )
        .unwrap_err();
        assert!(e.to_string().contains("perturb[1]"));
    }
}
