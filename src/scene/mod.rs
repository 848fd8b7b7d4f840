//! Scenes: configured tissues. The `[Nx, Ny, Nz, Ng]` lattice of MODEL.md, scene files, and running them.

pub mod figures;
pub mod file;
pub mod lattice;
pub mod run;
