//! Scenes: configured tissues. The `[Nx, Ny, Nz, Ng]` lattice of MODEL.md, scene files, running them, and
//! the supplement's calibration figure.

pub mod calibration;
pub mod figures;
pub mod file;
pub mod lattice;
pub mod migration;
pub mod migration_report;
pub mod run;
pub mod stats;
