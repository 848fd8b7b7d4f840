//! Checkpoints through the C ABI: a host saves a tissue to a file and creates a tissue from one. The file
//! is the checkpoint format of `io::checkpoint` (versioned, checksummed), written atomically.

use std::ffi::c_char;

use super::{boundary, c_str, epi_status, epi_tissue, model_ref, out_ref};
use crate::error::Error;
use crate::io::vtk::write_atomic;
use crate::model::Model;

/// Writes the complete state of `t` (nodes, time, random stream, options, event counts, the
/// triangulation's period) to the file `path` (UTF-8), atomically: a temporary sibling `<path>.tmp`,
/// fsync, rename, fsync of the folder, so that a crash leaves the previous file at `path` intact. User
/// forces are code, not state: they are not saved. The connectivity is rebuilt on loading (the same one
/// unless `epi_tissue_set_positions` moved nodes since the last remesh or step). A state that could not be
/// loaded back (nodes moved by `epi_tissue_set_positions` outside the box or onto each other) is refused
/// with `EPI_ERR_INVALID_ARGUMENT` and nothing is written. `EPI_ERR_IO` when the file cannot be written.
#[no_mangle]
pub unsafe extern "C" fn epi_tissue_save(t: *const epi_tissue, path: *const c_char) -> epi_status {
    boundary("epi_tissue_save", || {
        let m = model_ref(t)?;
        let path = c_str(path, "path")?;
        if path.is_empty() {
            return Err(Error::invalid("`path` is empty"));
        }
        let bytes = m.checkpoint(Vec::new());
        // What is saved must load: check by restoring (a triangulation build, like creating the tissue).
        Model::restore(&bytes).map_err(|e| {
            Error::invalid(format!(
                "`t` cannot be checkpointed as it is, it would not load ({e}); \
                 epi_tissue_set_positions moved nodes where no tissue can be built: move them back first"
            ))
        })?;
        write_atomic(std::path::Path::new(path), &bytes)
    })
}

/// Creates a tissue from a file written by `epi_tissue_save`; stepping it continues bit for bit as the
/// saved tissue would have (re-register user forces first). `EPI_ERR_IO` when the file cannot be read or
/// is not a valid checkpoint (truncated, corrupted, another format version); `*out` is then unchanged.
#[no_mangle]
pub unsafe extern "C" fn epi_tissue_load(
    path: *const c_char,
    out: *mut *mut epi_tissue,
) -> epi_status {
    boundary("epi_tissue_load", || {
        let out = out_ref(out, "out")?;
        let path = c_str(path, "path")?;
        let bytes =
            std::fs::read(path).map_err(|e| Error::Io(format!("`path` = {path:?}: {e}")))?;
        let (m, _) = Model::restore(&bytes).map_err(|e| match e {
            Error::Io(m) => Error::Io(format!("`path` = {path:?}: {m}")),
            other => other,
        })?;
        *out = Box::into_raw(Box::new(epi_tissue { inner: m }));
        Ok(())
    })
}
