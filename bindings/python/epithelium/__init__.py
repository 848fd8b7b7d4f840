"""epithelium: Python bindings (ctypes) over the C ABI of the epithelium solver for 3D epithelial tissues.

    import epithelium as epi
    with epi.Tissue.lattice(8, 10, 2, 1, perturb=(0.25, 0.25, 0.25), seed=1) as t:
        t.step(100)
        g, a = t.curvature()
        print(t.time, abs(g[a > 0]).mean(), t.energy())

The shared library ``libepithelium.so`` is found through ``EPITHELIUM_LIB``, next to the package, or in
``target/release`` / ``target/debug`` of the repository the package sits in (see ``epithelium._lib``), on
first use; a library of another C ABI version than :data:`EPI_ABI_VERSION` is refused with
:class:`LibraryError`.
"""

from ._lib import (
    APOPTOTIC,
    DIFFERENTIATED,
    EPI_ABI_VERSION,
    EPITHELIAL,
    GHOST,
    LIB_ENV,
    PROLIFERATIVE,
    STROMAL,
    Error,
    LibraryError,
    find_library,
    library_path,
)
from ._params import Params
from ._params import names as param_names
from ._tissue import Force, Tissue

__version__ = "0.1.0"


def abi_version() -> int:
    """The C ABI version of the loaded library (equal to :data:`EPI_ABI_VERSION` once loaded)."""
    from . import _lib

    return int(_lib.lib().epi_abi_version())


def library_version() -> str:
    """The crate version of the loaded library, e.g. "0.1.0"."""
    from . import _lib

    return _lib.lib().epi_version().decode()


__all__ = [
    "APOPTOTIC",
    "DIFFERENTIATED",
    "EPI_ABI_VERSION",
    "EPITHELIAL",
    "GHOST",
    "LIB_ENV",
    "PROLIFERATIVE",
    "STROMAL",
    "Error",
    "Force",
    "LibraryError",
    "Params",
    "Tissue",
    "abi_version",
    "find_library",
    "library_path",
    "library_version",
    "param_names",
]
