//! `epithelium`: 3D deformable simple-epithelium tissues (Germano, Johnston, Crampin, Osborne) behind a
//! stable C ABI.
//!
//! Cell centres are connected by a Delaunay triangulation of a domain periodic in x and y; linear springs
//! join neighbours, a bending potential acts on the discrete Gaussian curvature of the epithelial surface,
//! passive ghost nodes cap the tissue, and motion is overdamped. See `README.md` for the model decisions
//! and `include/epithelium.h` for the C ABI.
//!
//! Modules own one concern each: `geometry` the periodic box, `params` the model parameters, `tissue` the
//! node arrays, `scene` configured tissues, `io` output files, `host` the host-owned mode (forces on nodes a
//! framework owns), `ffi` the C ABI (the only `unsafe` code).

pub mod connectivity;
pub mod delaunay;
pub mod error;
pub mod ffi;
pub mod forces;
pub mod geometry;
pub mod host;
pub mod integrate;
pub mod io;
pub mod lifecycle;
pub mod mechanics;
pub mod memory;
pub mod model;
pub mod params;
pub mod scene;
pub mod tissue;

pub use error::{Error, Result};
pub use geometry::{PeriodicBox, Vec3};
pub use model::Model;
pub use params::Params;
pub use scene::lattice::{new_lattice, LatticeSize};
pub use tissue::{CellState, Kind, Tissue};
