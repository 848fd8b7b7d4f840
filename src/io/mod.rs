//! Output formats. VTK for ParaView; CSV time series and checkpoints arrive with the simulation.

pub mod checkpoint;
pub mod plot;
pub mod vtk;
