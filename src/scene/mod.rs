//! Scenes: configured tissues. For now, the `[Nx, Ny, Nz, Ng]` lattice of MODEL.md.

pub mod lattice;
