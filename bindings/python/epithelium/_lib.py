"""Loading ``libepithelium`` and declaring the C ABI (``include/epithelium.h``, version 1) for ctypes.

The shared library is looked up, in this order:

1. the path in the environment variable ``EPITHELIUM_LIB`` (it must exist);
2. next to the package: ``libepithelium.so`` inside the installed ``epithelium`` directory, or beside it;
3. ``target/release`` then ``target/debug`` of the cargo repository the package sits in (the first
   directory above the package that holds a ``Cargo.toml``), which is where ``cargo build`` puts it; this
   also finds the library from a virtual environment created inside the repository (``target/pyenv``).

The library's ``epi_abi_version()`` must equal :data:`EPI_ABI_VERSION`, the version these bindings were
written for; any other library is refused with :class:`LibraryError`.
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading
from ctypes import (
    CFUNCTYPE,
    POINTER,
    Structure,
    c_char_p,
    c_double,
    c_int32,
    c_size_t,
    c_uint32,
    c_uint64,
    c_void_p,
)
from pathlib import Path
from typing import List, Mapping, Optional, Tuple

#: The C ABI version (``EPI_ABI_VERSION`` of ``include/epithelium.h``) these bindings were written for.
EPI_ABI_VERSION = 1

#: The environment variable naming the shared library to load.
LIB_ENV = "EPITHELIUM_LIB"

# Status codes (epi_status).
EPI_OK = 0
EPI_ERR_NULL = 1
EPI_ERR_INVALID_ARGUMENT = 2
EPI_ERR_BUFFER_TOO_SMALL = 3
EPI_ERR_NUMERICAL = 4
EPI_ERR_GEOMETRY = 5
EPI_ERR_CALLBACK = 6
EPI_ERR_IO = 7
EPI_ERR_PANIC = 8

STATUS_NAMES = {
    EPI_OK: "EPI_OK",
    EPI_ERR_NULL: "EPI_ERR_NULL",
    EPI_ERR_INVALID_ARGUMENT: "EPI_ERR_INVALID_ARGUMENT",
    EPI_ERR_BUFFER_TOO_SMALL: "EPI_ERR_BUFFER_TOO_SMALL",
    EPI_ERR_NUMERICAL: "EPI_ERR_NUMERICAL",
    EPI_ERR_GEOMETRY: "EPI_ERR_GEOMETRY",
    EPI_ERR_CALLBACK: "EPI_ERR_CALLBACK",
    EPI_ERR_IO: "EPI_ERR_IO",
    EPI_ERR_PANIC: "EPI_ERR_PANIC",
}

# Node kinds and cell states.
GHOST = 0
STROMAL = 1
EPITHELIAL = 2
PROLIFERATIVE = 0
DIFFERENTIATED = 1
APOPTOTIC = 2


class Error(Exception):
    """A failed call into the library (or a refused argument on the Python side).

    ``status`` is the ``epi_status`` code, ``status_name`` its name (``"EPI_ERR_INVALID_ARGUMENT"``, ...)
    and ``message`` the library's ``epi_last_error()`` text, which names the function, the argument and the
    value that was wrong.
    """

    def __init__(self, status: int, message: str, status_name: Optional[str] = None):
        self.status = int(status)
        self.status_name = status_name or STATUS_NAMES.get(self.status, "EPI_UNKNOWN_STATUS")
        self.message = message
        super().__init__(f"{self.status_name}: {message}")

    def __reduce__(self):  # type: ignore[no-untyped-def]
        # Pickled with its three fields (the default would call Error(str(self)) and fail), so that an
        # error raised in another process (a Dask worker) arrives whole.
        return (type(self), (self.status, self.message, self.status_name))


class LibraryError(ImportError):
    """``libepithelium`` could not be found or loaded, or its C ABI version is not the one expected."""


class _Params(Structure):
    """``epi_params`` of ABI version 1 (26 named doubles and 18 reserved ones)."""

    _fields_ = [
        (name, c_double)
        for name in (
            "k",
            "p_same",
            "p_diff",
            "nu",
            "cutoff",
            "k_ghost",
            "rest_length",
            "alpha",
            "beta",
            "dt",
            "division_separation",
            "growth_time",
            "cycle_min",
            "cycle_max",
            "apoptosis_duration",
            "min_death_age",
            "critical_area",
            "proliferative_half_width",
            "migratory_half_width",
            "z_gap",
            "bending_delta",
            "cell_triangulation",
            "bending_supplement",
            "bending_closed_stars",
            "stroma_fixed_z",
            "stroma_fixed",
        )
    ] + [("reserved", c_double * 18)]


class _Events(Structure):
    """``epi_events``."""

    _fields_ = [
        ("divisions", c_uint64),
        ("apoptosis_onsets", c_uint64),
        ("apoptotic_removals", c_uint64),
        ("anoikis_removals", c_uint64),
        ("rebuilds", c_uint64),
        ("repairs", c_uint64),
    ]


#: ``epi_force_fn``: ``int32_t (*)(void *user, size_t n, const double *xyz, const int32_t *kinds, double t,
#: double *fxyz)``.
FORCE_FN = CFUNCTYPE(
    c_int32, c_void_p, c_size_t, POINTER(c_double), POINTER(c_int32), c_double, POINTER(c_double)
)

_T = c_void_p  # epi_tissue *
_D = POINTER(c_double)
_SZ = POINTER(c_size_t)
_S = c_int32  # epi_status

# name: (restype, argtypes)
_PROTOTYPES = {
    "epi_abi_version": (c_uint32, []),
    "epi_version": (c_char_p, []),
    "epi_last_error": (c_char_p, []),
    "epi_status_name": (c_char_p, [c_int32]),
    "epi_params_default": (None, [POINTER(_Params)]),
    "epi_params_set": (_S, [POINTER(_Params), c_char_p, c_double]),
    "epi_params_get": (_S, [POINTER(_Params), c_char_p, _D]),
    "epi_params_count": (c_size_t, []),
    "epi_params_name": (c_char_p, [c_size_t]),
    "epi_tissue_new_lattice": (
        _S,
        [c_uint32, c_uint32, c_uint32, c_uint32, _D, POINTER(_Params), c_uint64, POINTER(_T)],
    ),
    "epi_tissue_new": (
        _S,
        [c_size_t, _D, POINTER(c_int32), c_double, c_double, POINTER(_Params), c_uint64, POINTER(_T)],
    ),
    "epi_tissue_free": (None, [_T]),
    "epi_tissue_len": (c_size_t, [_T]),
    "epi_tissue_time": (_S, [_T, _D]),
    "epi_tissue_box": (_S, [_T, _D, _D]),
    "epi_tissue_positions": (_S, [_T, _D, c_size_t]),
    "epi_tissue_kinds": (_S, [_T, POINTER(c_int32), c_size_t]),
    "epi_tissue_ids": (_S, [_T, POINTER(c_uint64), c_size_t]),
    "epi_tissue_set_positions": (_S, [_T, _D, c_size_t]),
    "epi_tissue_remesh": (_S, [_T]),
    "epi_tissue_edges": (_S, [_T, POINTER(c_uint32), c_size_t, _SZ]),
    "epi_tissue_edge_shifts": (_S, [_T, POINTER(c_int32), c_size_t, _SZ]),
    "epi_tissue_surface": (_S, [_T, POINTER(c_uint32), c_size_t, _SZ]),
    "epi_tissue_energy": (_S, [_T, _D, _D]),
    "epi_tissue_forces": (_S, [_T, _D, c_size_t]),
    "epi_tissue_curvature": (_S, [_T, _D, _D, c_size_t]),
    "epi_tissue_step": (_S, [_T, c_uint64]),
    "epi_tissue_add_force": (_S, [_T, FORCE_FN, c_void_p, POINTER(c_uint32)]),
    "epi_tissue_remove_force": (_S, [_T, c_uint32]),
    "epi_tissue_set_option": (_S, [_T, c_char_p, c_double]),
    "epi_tissue_get_option": (_S, [_T, c_char_p, _D]),
    "epi_tissue_set_method": (_S, [_T, c_char_p, c_double]),
    "epi_tissue_get_method": (_S, [_T, POINTER(c_char_p), _D]),
    "epi_tissue_states": (_S, [_T, POINTER(c_int32), c_size_t]),
    "epi_tissue_ages": (_S, [_T, _D, c_size_t]),
    "epi_tissue_events": (_S, [_T, POINTER(_Events)]),
}


def library_filename() -> str:
    """The platform's file name of the shared library."""
    if sys.platform == "darwin":
        return "libepithelium.dylib"
    if sys.platform.startswith("win"):
        return "epithelium.dll"
    return "libepithelium.so"


def candidates(package_dir: Optional[Path] = None) -> List[Tuple[Path, str]]:
    """The places searched when ``EPITHELIUM_LIB`` is not set, in order, each with why it is searched."""
    pkg = Path(package_dir if package_dir is not None else Path(__file__).resolve().parent)
    name = library_filename()
    out = [(pkg / name, "next to the package"), (pkg.parent / name, "next to the package")]
    for d in [pkg, *pkg.parents]:
        if (d / "Cargo.toml").is_file():
            for profile in ("release", "debug"):
                out.append((d / "target" / profile / name, f"target/{profile} of the repository {d}"))
            break
    return out


def find_library(
    environ: Optional[Mapping[str, str]] = None, package_dir: Optional[Path] = None
) -> Path:
    """The path of the shared library to load (see the module documentation for the order)."""
    env = os.environ if environ is None else environ
    explicit = env.get(LIB_ENV, "")
    if explicit:
        p = Path(explicit)
        if not p.is_file():
            raise LibraryError(f"{LIB_ENV} = {explicit!r} is not a file")
        return p
    tried = candidates(package_dir)
    for p, _ in tried:
        if p.is_file():
            return p
    places = "\n  ".join(f"{p} ({why})" for p, why in tried) or "(nothing)"
    raise LibraryError(
        f"cannot find {library_filename()}: {LIB_ENV} is not set and it is in none of\n  {places}\n"
        "build it with `cargo build --release` in the epithelium repository, or set "
        f"{LIB_ENV} to its path"
    )


def load(path: Path, expected_abi: int = EPI_ABI_VERSION) -> ctypes.CDLL:
    """Loads the library at ``path``, checks its ABI version against ``expected_abi`` and declares every
    call. Raises :class:`LibraryError` when it cannot be loaded, lacks a call, or has another ABI version."""
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as e:
        raise LibraryError(f"cannot load {path}: {e}") from e
    try:
        abi = lib.epi_abi_version
    except AttributeError as e:
        raise LibraryError(f"{path} is not an epithelium library: it has no epi_abi_version()") from e
    abi.restype, abi.argtypes = c_uint32, []
    got = abi()
    if got != expected_abi:
        raise LibraryError(
            f"{path} has C ABI version {got}, but these Python bindings were written for version "
            f"{expected_abi} (EPI_ABI_VERSION): refusing to use it; build the library and the bindings "
            f"from the same release, or point {LIB_ENV} at a library of ABI version {expected_abi}"
        )
    for name, (restype, argtypes) in _PROTOTYPES.items():
        try:
            f = getattr(lib, name)
        except AttributeError as e:
            raise LibraryError(f"{path} (ABI version {got}) lacks {name}()") from e
        f.restype, f.argtypes = restype, argtypes
    return lib


_lock = threading.Lock()
_lib: Optional[ctypes.CDLL] = None
_lib_path: Optional[Path] = None


def lib() -> ctypes.CDLL:
    """The loaded library (found and loaded on first use)."""
    global _lib, _lib_path
    if _lib is None:
        with _lock:
            if _lib is None:
                p = find_library()
                _lib = load(p)
                _lib_path = p
    return _lib


def library_path() -> Path:
    """The path of the loaded library (loading it if needed)."""
    lib()
    assert _lib_path is not None
    return _lib_path


def last_error() -> str:
    msg = lib().epi_last_error()
    return msg.decode("utf-8", "replace") if msg else ""


def status_name(status: int) -> str:
    s = lib().epi_status_name(status)
    return s.decode() if s else "EPI_UNKNOWN_STATUS"


def check(status: int) -> None:
    """Raises :class:`Error` with the library's message unless ``status`` is ``EPI_OK``."""
    if status != EPI_OK:
        raise Error(status, last_error(), status_name(status))


def invalid(message: str) -> Error:
    """An argument refused on the Python side, reported like the library does."""
    return Error(EPI_ERR_INVALID_ARGUMENT, message)
