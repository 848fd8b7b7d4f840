"""``Tissue``: an owned ``epi_tissue`` handle with numpy arrays in and out."""

from __future__ import annotations

import ctypes
import numbers
from ctypes import byref, c_char_p, c_double, c_int32, c_size_t, c_uint32, c_uint64, c_void_p
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _lib
from ._lib import EPI_ERR_NULL, Error
from ._params import Params, as_params

#: A user force: ``f(xyz, kinds, t) -> (n, 3) array``; ``xyz`` is an (n, 3) float64 array (a copy), ``kinds``
#: an (n,) int32 array, ``t`` the time in hours.
Force = Callable[[np.ndarray, np.ndarray, float], Any]

ParamsLike = Union[None, Params, Mapping[str, float]]


def _ptr(a: np.ndarray, ctype: Any) -> Any:
    """A pointer to the data of the contiguous array ``a``, typed for ctypes."""
    return a.ctypes.data_as(ctypes.POINTER(ctype))


def _dptr(a: np.ndarray) -> Any:
    return _ptr(a, c_double)


def _uint(value: Any, name: str, func: str, bits: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise _lib.invalid(f"{func}: invalid argument: `{name}` = {value!r} is not an integer")
    v = int(value)
    if not 0 <= v < 2**bits:
        raise _lib.invalid(f"{func}: invalid argument: `{name}` = {v} is out of range [0, 2^{bits})")
    return v


def _float(value: Any, name: str, func: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise _lib.invalid(f"{func}: invalid argument: `{name}` = {value!r} is not a number") from None


def _xyz(xyz: Any, func: str, n: Optional[int] = None) -> np.ndarray:
    try:
        a = np.ascontiguousarray(xyz, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise _lib.invalid(f"{func}: invalid argument: `xyz` is not an array of numbers ({e})") from None
    if a.ndim != 2 or a.shape[1] != 3 or (n is not None and a.shape[0] != n):
        want = f"({n}, 3)" if n is not None else "(n, 3)"
        raise _lib.invalid(f"{func}: invalid argument: `xyz` has shape {a.shape}, expected {want}")
    return a


class Tissue:
    """A tissue: nodes in a box periodic in x and y, their connectivity, forces and time.

    Create one with :meth:`lattice` or :meth:`from_arrays`. Arrays returned are fresh numpy copies in the
    tissue's current node order (:attr:`ids` maps it to stable ids). Every failing call raises
    :class:`epithelium.Error`, and a failed call leaves the tissue as it was. The handle is released by
    :meth:`close`, by leaving a ``with`` block, or when the object is garbage-collected.
    """

    def __init__(self, _handle: c_void_p, _token: object = None):
        if _token is not _PRIVATE:
            raise TypeError("create a Tissue with Tissue.lattice(...) or Tissue.from_arrays(...)")
        self._h: Optional[c_void_p] = _handle
        self._lib = _lib.lib()
        # id -> (ctypes callback, Python callable): kept alive as long as the tissue (the library holds
        # the C function pointer).
        self._forces: Dict[int, Tuple[Any, Force]] = {}
        # Where a callback puts the exception it caught, for step() to re-raise; a list, not a reference to
        # self, so that callbacks do not make a reference cycle with the tissue.
        self._pending: List[BaseException] = []
        # True while epi_tissue_step runs: the library holds the tissue then, so a user force must not call
        # back into it (a read would alias the step's mutable borrow; remove_force or close would pull
        # memory from under it).
        self._stepping = False

    # -- creation and release -------------------------------------------------------------------------

    @classmethod
    def lattice(
        cls,
        nx: int,
        ny: int,
        nz: int,
        ng: int,
        perturb: Sequence[float] = (0.0, 0.0, 0.0),
        params: ParamsLike = None,
        seed: int = 1,
    ) -> "Tissue":
        """The ``[nx, ny, nz, ng]`` lattice of MODEL.md (``(nz + 2 ng) nx ny`` nodes, box ``nx`` by
        ``(sqrt 3 / 2) ny``), each coordinate displaced by ``U(-a, a)`` with ``a = perturb[axis]``, drawn
        from ``seed``. ``params``: ``None`` (defaults), a :class:`Params` or a dict of overrides."""
        f = "epi_tissue_new_lattice"
        size = [_uint(v, name, f, 32) for v, name in zip((nx, ny, nz, ng), ("nx", "ny", "nz", "ng"))]
        try:
            p = np.ascontiguousarray(perturb, dtype=np.float64)
        except (TypeError, ValueError):
            raise _lib.invalid(f"{f}: invalid argument: `perturb` = {perturb!r} is not 3 numbers") from None
        if p.shape != (3,):
            raise _lib.invalid(f"{f}: invalid argument: `perturb` has shape {p.shape}, expected (3,)")
        prm = as_params(params)
        out = c_void_p()
        lib = _lib.lib()
        _lib.check(
            lib.epi_tissue_new_lattice(
                *size, _dptr(p), prm._ptr() if prm is not None else None, _uint(seed, "seed", f, 64),
                byref(out),
            )
        )
        return cls(out, _PRIVATE)

    @classmethod
    def from_arrays(
        cls,
        xyz: Any,
        kinds: Any,
        box: Sequence[float],
        params: ParamsLike = None,
        seed: int = 1,
    ) -> "Tissue":
        """A tissue of arbitrary nodes: ``xyz`` (n, 3) positions with x in ``[0, box[0])`` and y in
        ``[0, box[1])``, ``kinds`` (n,) of :data:`GHOST`, :data:`STROMAL`, :data:`EPITHELIAL`; node ids are
        ``0 .. n-1``."""
        f = "epi_tissue_new"
        a = _xyz(xyz, f)
        n = a.shape[0]
        k = np.asarray(kinds)
        if k.shape != (n,):
            raise _lib.invalid(f"{f}: invalid argument: `kinds` has shape {k.shape}, expected ({n},)")
        if n and k.dtype.kind not in "iu":
            raise _lib.invalid(f"{f}: invalid argument: `kinds` has dtype {k.dtype}, expected integers")
        if n and (k.min() < -(2**31) or k.max() >= 2**31):
            i = int(np.argmax((k < -(2**31)) | (k >= 2**31)))
            raise _lib.invalid(f"{f}: invalid argument: `kinds[{i}]` = {k[i]} is not a node kind")
        k = np.ascontiguousarray(k, dtype=np.int32)
        try:
            bx, by = box
        except (TypeError, ValueError):
            raise _lib.invalid(f"{f}: invalid argument: `box` = {box!r} must be (box_x, box_y)") from None
        prm = as_params(params)
        out = c_void_p()
        _lib.check(
            _lib.lib().epi_tissue_new(
                n, _dptr(a), _ptr(k, c_int32), _float(bx, "box_x", f), _float(by, "box_y", f),
                prm._ptr() if prm is not None else None, _uint(seed, "seed", f, 64), byref(out),
            )
        )
        return cls(out, _PRIVATE)

    def close(self) -> None:
        """Releases the handle (idempotent); every later call raises :class:`Error`."""
        if getattr(self, "_stepping", False):
            self._handle("epi_tissue_free")  # raises: not from inside a user force
        h, self._h = getattr(self, "_h", None), None
        if h is not None:
            self._lib.epi_tissue_free(h)
        # Only now that the library no longer holds them may the callbacks go.
        if hasattr(self, "_forces"):
            self._forces.clear()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass

    def __enter__(self) -> "Tissue":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return self._h is None

    def _handle(self, func: str) -> c_void_p:
        if self._h is None:
            raise Error(EPI_ERR_NULL, f"{func}: the tissue was closed")
        if self._stepping:
            raise _lib.invalid(
                f"{func}: the tissue is stepping: a user force must not call back into its own tissue "
                "(it is given the positions, kinds and time)"
            )
        return self._h

    # -- scalar queries -------------------------------------------------------------------------------

    def __len__(self) -> int:
        """Number of nodes, ghosts included."""
        return int(self._lib.epi_tissue_len(self._handle("epi_tissue_len")))

    def len(self) -> int:
        """Number of nodes, ghosts included (same as ``len(tissue)``)."""
        return len(self)

    @property
    def time(self) -> float:
        """The tissue's time (h)."""
        v = c_double()
        _lib.check(self._lib.epi_tissue_time(self._handle("epi_tissue_time"), byref(v)))
        return v.value

    @property
    def box(self) -> Tuple[float, float]:
        """The periodic box lengths ``(box_x, box_y)``."""
        x, y = c_double(), c_double()
        _lib.check(self._lib.epi_tissue_box(self._handle("epi_tissue_box"), byref(x), byref(y)))
        return (x.value, y.value)

    # -- per-node arrays ------------------------------------------------------------------------------

    def _per_node(self, func: str, dtype: Any, ctype: Any, width: int = 1) -> np.ndarray:
        h = self._handle(func)
        n = len(self)
        a = np.empty((n, width) if width > 1 else (n,), dtype=dtype)
        _lib.check(getattr(self._lib, func)(h, _ptr(a, ctype), a.size))
        return a

    @property
    def positions(self) -> np.ndarray:
        """Positions, (n, 3) float64."""
        return self._per_node("epi_tissue_positions", np.float64, c_double, 3)

    @property
    def kinds(self) -> np.ndarray:
        """Node kinds, (n,) int32: :data:`GHOST` 0, :data:`STROMAL` 1, :data:`EPITHELIAL` 2."""
        return self._per_node("epi_tissue_kinds", np.int32, c_int32)

    @property
    def ids(self) -> np.ndarray:
        """Stable node ids, (n,) uint64, in the current node order."""
        return self._per_node("epi_tissue_ids", np.uint64, c_uint64)

    @property
    def states(self) -> np.ndarray:
        """Cell states, (n,) int32: :data:`PROLIFERATIVE` 0, :data:`DIFFERENTIATED` 1, :data:`APOPTOTIC` 2."""
        return self._per_node("epi_tissue_states", np.int32, c_int32)

    @property
    def ages(self) -> np.ndarray:
        """Ages since birth (h), (n,) float64."""
        return self._per_node("epi_tissue_ages", np.float64, c_double)

    def forces(self) -> np.ndarray:
        """Model forces at the current positions and connectivity, (n, 3): ``-grad(U_s + U_b)`` on cells,
        the ghost springs on ghosts; user forces excluded."""
        return self._per_node("epi_tissue_forces", np.float64, c_double, 3)

    def energy(self) -> Tuple[float, float]:
        """``(spring, bending)``: ``U_s`` and ``U_b`` at the current positions and connectivity."""
        s, b = c_double(), c_double()
        _lib.check(self._lib.epi_tissue_energy(self._handle("epi_tissue_energy"), byref(s), byref(b)))
        return (s.value, b.value)

    def curvature(self) -> Tuple[np.ndarray, np.ndarray]:
        """``(G, A)``, each (n,) float64: the discrete Gaussian curvature ``G_i`` and area ``A_i`` of each
        node of the epithelial surface (both 0 for nodes not on it)."""
        h = self._handle("epi_tissue_curvature")
        n = len(self)
        g, a = np.empty(n), np.empty(n)
        _lib.check(self._lib.epi_tissue_curvature(h, _dptr(g), _dptr(a), n))
        return g, a

    # -- connectivity ---------------------------------------------------------------------------------

    def _sized(self, func: str, dtype: Any, ctype: Any, width: int) -> np.ndarray:
        h = self._handle(func)
        call = getattr(self._lib, func)
        needed = c_size_t()
        _lib.check(call(h, None, 0, byref(needed)))
        a = np.empty((needed.value // width, width), dtype=dtype)
        if a.size:
            _lib.check(call(h, _ptr(a, ctype), a.size, byref(needed)))
        return a

    def edges(self) -> np.ndarray:
        """Edges of the connectivity, (m, 2) uint32 node-index pairs (first <= second), sorted."""
        return self._sized("epi_tissue_edges", np.uint32, c_uint32, 2)

    def edge_shifts(self) -> np.ndarray:
        """Per edge, (m, 2) int32: the periodic image of the second node is
        ``r_j + (sx box_x, sy box_y, 0)``."""
        return self._sized("epi_tissue_edge_shifts", np.int32, c_int32, 2)

    def surface(self) -> np.ndarray:
        """Triangles of the epithelial surface, (k, 3) uint32 node-index triples, normals pointing away
        from the stroma."""
        return self._sized("epi_tissue_surface", np.uint32, c_uint32, 3)

    def remesh(self) -> None:
        """Rebuilds the connectivity from the current positions."""
        _lib.check(self._lib.epi_tissue_remesh(self._handle("epi_tissue_remesh")))

    def set_positions(self, xyz: Any) -> None:
        """Moves the nodes to ``xyz`` ((n, 3), finite) without wrapping and without re-triangulating."""
        f = "epi_tissue_set_positions"
        h = self._handle(f)
        a = _xyz(xyz, f, len(self))
        _lib.check(self._lib.epi_tissue_set_positions(h, _dptr(a), a.size))

    # -- stepping -------------------------------------------------------------------------------------

    def step(self, n: int = 1) -> None:
        """Advances ``n`` steps of ``dt`` (forward Euler unless :meth:`set_method` chose another), events
        included. When a step fails it is undone (the steps before it are kept) and :class:`Error` is
        raised; when a user force raised, that exception is re-raised instead (with the library's message
        as a note)."""
        f = "epi_tissue_step"
        h = self._handle(f)
        nsteps = _uint(n, "nsteps", f, 64)
        self._pending.clear()
        self._stepping = True
        try:
            status = self._lib.epi_tissue_step(h, nsteps)
        finally:
            self._stepping = False
        if status == _lib.EPI_OK:
            self._pending.clear()
            return
        err = Error(status, _lib.last_error(), _lib.status_name(status))
        if self._pending:
            exc = self._pending[0]
            self._pending.clear()
            if hasattr(exc, "add_note"):
                exc.add_note(f"(raised in a user force; {err})")
            raise exc
        raise err

    def add_force(self, force: Force) -> int:
        """Registers a user force ``force(xyz, kinds, t) -> (n, 3)``, added to the model forces at every
        step; returns its id for :meth:`remove_force`. An exception raised by ``force`` (or a result of the
        wrong shape) aborts the step, which is undone, and :meth:`step` re-raises it."""
        f = "epi_tissue_add_force"
        h = self._handle(f)
        if not callable(force):
            raise _lib.invalid(f"{f}: invalid argument: `f` = {force!r} is not callable")
        pending = self._pending

        def trampoline(_user, n, xyz, kinds, t, fxyz):  # type: ignore[no-untyped-def]
            try:
                x = np.ctypeslib.as_array(xyz, shape=(n, 3)).copy()
                k = np.ctypeslib.as_array(kinds, shape=(n,)).copy()
                r = np.asarray(force(x, k, t), dtype=np.float64)
                if r.shape != (n, 3):
                    raise Error(
                        _lib.EPI_ERR_INVALID_ARGUMENT,
                        f"user force {force!r} returned an array of shape {r.shape}, expected ({n}, 3)",
                    )
                np.ctypeslib.as_array(fxyz, shape=(n, 3))[...] = r
                return 0
            except BaseException as e:  # noqa: BLE001 - nothing may unwind into the library
                pending.append(e)
                return 1

        cb = _lib.FORCE_FN(trampoline)
        fid = c_uint32()
        _lib.check(self._lib.epi_tissue_add_force(h, cb, None, byref(fid)))
        self._forces[fid.value] = (cb, force)
        return fid.value

    def remove_force(self, force_id: int) -> None:
        """Removes the user force ``force_id`` (an id from :meth:`add_force`)."""
        f = "epi_tissue_remove_force"
        h = self._handle(f)
        _lib.check(self._lib.epi_tissue_remove_force(h, _uint(force_id, "id", f, 32)))
        self._forces.pop(int(force_id), None)

    # -- options and events ---------------------------------------------------------------------------

    def set_option(self, name: str, value: float) -> None:
        """Switches a rule: "proliferation" (0 off, 1 all, 2 by region), "renewal", "anoikis",
        "density_death", "z_anchor", "pin" (0/1), "pin_height" (z)."""
        f = "epi_tissue_set_option"
        h = self._handle(f)
        _lib.check(self._lib.epi_tissue_set_option(h, _name(name, f), _float(value, "value", f)))

    def get_option(self, name: str) -> float:
        """Reads an option ("pin" is 1 when pinned; "pin_height" is NaN when not)."""
        f = "epi_tissue_get_option"
        h = self._handle(f)
        v = c_double()
        _lib.check(self._lib.epi_tissue_get_option(h, _name(name, f), byref(v)))
        return v.value

    def set_method(self, name: str, tolerance: float = 0.0) -> None:
        """Sets the time-stepping method: "euler" (the default), "heun", "rk4" (tolerance 0), "bs32"
        (error tolerance, CD) or "capped_euler" (displacement cap, CD) with a tolerance > 0."""
        f = "epi_tissue_set_method"
        h = self._handle(f)
        _lib.check(self._lib.epi_tissue_set_method(h, _name(name, f), _float(tolerance, "tolerance", f)))

    @property
    def method(self) -> Tuple[str, float]:
        """The time-stepping method's name and tolerance (0 for the fixed-step methods)."""
        f = "epi_tissue_get_method"
        h = self._handle(f)
        name, tol = c_char_p(), c_double()
        _lib.check(self._lib.epi_tissue_get_method(h, byref(name), byref(tol)))
        return (name.value or b"").decode(), tol.value

    def events(self) -> Dict[str, int]:
        """Event counts since creation: divisions, apoptosis_onsets, apoptotic_removals,
        anoikis_removals, rebuilds, repairs."""
        e = _lib._Events()
        _lib.check(self._lib.epi_tissue_events(self._handle("epi_tissue_events"), byref(e)))
        return {name: int(getattr(e, name)) for name, _ in _lib._Events._fields_}

    def __repr__(self) -> str:
        if self._h is None:
            return "<epithelium.Tissue (closed)>"
        if self._stepping:
            return "<epithelium.Tissue (stepping)>"
        return f"<epithelium.Tissue {len(self)} nodes, box {self.box}, t = {self.time} h>"


def _name(name: object, func: str) -> bytes:
    if not isinstance(name, str):
        raise _lib.invalid(f"{func}: invalid argument: `name` = {name!r} is not a string")
    return name.encode()


_PRIVATE = object()

__all__ = ["Tissue", "Force"]
