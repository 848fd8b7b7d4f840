"""Scene files (the TOML that ``epithelium run`` reads) in Python, and one realisation of a scene run
through the library exactly as ``epithelium run`` runs it.

    from epithelium.scene import Scene
    s = Scene.load("scenes/relaxation.toml")
    series = s.run_realisation(seed=s.seed)      # realisation 0 of the command-line program
    series["t"], series["mean_abs_G"]            # numpy arrays, one entry per sample

The C ABI has no scene call, so the file is read here (``tomllib``, or ``tomli`` before Python 3.11) and
turned into the calls the program makes itself (``src/scene/run.rs``): a lattice of the scene's size and
perturbation with the variant's parameters and seed, the turnover and constraint options, the method;
then steps in chunks of ``sample_every`` with a sample after each. Nothing of the model is computed in
Python: a sample is the library's curvature, energies, kinds, states, positions and event counts, reduced
in the same order as the program reduces them, so the time series are equal bit for bit to the CSV files
of ``epithelium run`` (``tests/test_ensemble.py`` checks it against the program for the scenes of the
repository).

Reading is as strict as the program's: an unknown key, a value of the wrong type or an impossible value
raises :class:`epithelium.Error` naming the file, the key and the reason. The parameter values are checked
by the library (``epi_params_set``).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple, Union

import numpy as np

from . import _lib
from ._format import round_half_away, rust_display, rust_e
from ._lib import EPITHELIAL, Error
from ._params import Params
from ._tissue import Tissue

#: The columns of a realisation's time series, in the order of the program's CSV files.
COLUMNS: Tuple[str, ...] = (
    "t", "mean_G", "mean_abs_G", "spring_energy", "bending_energy", "ghost", "stromal", "epithelial",
    "proliferative", "differentiated", "apoptotic", "epithelial_z_range", "divisions",
    "apoptosis_onsets", "apoptotic_removals", "anoikis_removals", "rebuilds", "repairs",
)
#: Columns of floating-point values; the others are counts.
FLOAT_COLUMNS = frozenset({"t", "mean_G", "mean_abs_G", "spring_energy", "bending_energy", "epithelial_z_range"})
_EVENTS = ("divisions", "apoptosis_onsets", "apoptotic_removals", "anoikis_removals", "rebuilds", "repairs")

PROLIFERATION = {"off": 0, "all": 1, "by_region": 2}
#: Methods without a tolerance (it must be 0) and with one (finite and > 0).
FIXED_METHODS = ("euler", "heun", "rk4")
ADAPTIVE_METHODS = ("bs32", "capped_euler")

Series = Dict[str, np.ndarray]


def _invalid(msg: str) -> Error:
    return _lib.invalid(msg)


@dataclass(frozen=True)
class Variant:
    """One fully resolved configuration of a scene (``src/scene/file.rs::Variant``)."""

    name: str
    #: Every model parameter, ``(name, value)`` in the library's order.
    params: Tuple[Tuple[str, float], ...]
    proliferation: str = "off"
    renewal: bool = False
    anoikis: bool = False
    density_death: bool = False
    z_anchor: bool = False
    #: Fixed geometry: epithelial z pinned at the initial mean epithelial height.
    pin: bool = False
    method: str = "euler"
    tolerance: float = 0.0

    def params_dict(self) -> Dict[str, float]:
        return dict(self.params)


@dataclass(frozen=True)
class Scene:
    """A checked scene file. Plain data (frozen, picklable): it can be shipped to other processes."""

    name: str
    size: Tuple[int, int, int, int]
    perturb: Tuple[float, float, float]
    duration: float
    realisations: int
    seed: int
    sample_every: float
    variants: Tuple[Variant, ...]
    description: str = ""
    frame_every: float = 0.0
    method: str = "euler"
    tolerance: float = 0.0
    #: ``[measure.migration]`` as ``(from, track_every, speed_bin)``, or None. Checked as the program does;
    #: the migration measurements themselves are computed by the program (``epithelium run``), not here:
    #: the time series are the same either way.
    migration: Optional[Tuple[float, float, float]] = None
    #: Where it was read from (prefixes messages).
    origin: str = field(default="<scene>", compare=False)

    # -- reading ------------------------------------------------------------------------------------------

    @classmethod
    def load(cls, path: Union[str, Path]) -> "Scene":
        """Reads and checks a scene file."""
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as e:
            raise Error(_lib.EPI_ERR_IO, f"{p}: {e.strerror or e}") from None
        return cls.parse(text, str(p))

    @classmethod
    def parse(cls, text: str, origin: str = "<scene>") -> "Scene":
        """Parses and checks scene text; ``origin`` (the file name) prefixes every message."""
        toml = _toml()
        try:
            raw = toml.loads(text)
        except toml.TOMLDecodeError as e:
            raise _invalid(f"{origin}: {e}") from None
        return _parse(raw, origin)

    # -- use ----------------------------------------------------------------------------------------------

    def variant(self, name: Optional[Union[str, Variant]] = None) -> Variant:
        """The variant called ``name`` (a :class:`Variant` is returned as is; ``None``: the first)."""
        if isinstance(name, Variant):
            return name
        if name is None:
            return self.variants[0]
        for v in self.variants:
            if v.name == name:
                return v
        known = ", ".join(f"`{v.name}`" for v in self.variants)
        raise _invalid(f"{self.origin}: no variant `{name}` (the scene has {known})")

    def params(self, variant: Optional[Union[str, Variant]] = None,
               overrides: Optional[Mapping[str, float]] = None) -> Params:
        """The parameters of ``variant`` with ``overrides`` applied (checked like the file's, so
        ``cycle_min`` and ``cycle_max`` may come in either order) and ``dt <= sample_every``."""
        v = self.variant(variant)
        p = Params()
        _apply_params(p, v.params_dict(), f"{self.origin}: variant `{v.name}`")
        if overrides:
            _apply_params(p, dict(overrides), f"{self.origin}: variant `{v.name}`: parameter overrides")
        if p["dt"] > self.sample_every:
            raise _invalid(
                f"{self.origin}: variant `{v.name}`: `dt` = {rust_display(p['dt'])} exceeds "
                f"`run.sample_every` = {rust_display(self.sample_every)}"
            )
        return p

    def tissue(self, variant: Optional[Union[str, Variant]] = None, seed: Optional[int] = None,
               overrides: Optional[Mapping[str, float]] = None) -> Tissue:
        """The initial tissue of a realisation (``src/scene/run.rs::build_model``): the scene's lattice
        from ``seed`` (default the scene's), the variant's parameters (with ``overrides``), options and
        method."""
        v = self.variant(variant)
        p = self.params(v, overrides)
        t = Tissue.lattice(*self.size, perturb=self.perturb, params=p,
                           seed=self.seed if seed is None else seed)
        try:
            t.set_option("proliferation", PROLIFERATION[v.proliferation])
            t.set_option("renewal", float(v.renewal))
            t.set_option("anoikis", float(v.anoikis))
            t.set_option("density_death", float(v.density_death))
            t.set_option("z_anchor", float(v.z_anchor))
            if v.pin:
                t.set_option("pin", 1.0)  # at the current (initial) mean epithelial height
            t.set_method(v.method, v.tolerance)
        except BaseException:
            t.close()
            raise
        return t

    def run_realisation(self, variant: Optional[Union[str, Variant]] = None, seed: Optional[int] = None,
                        duration: Optional[float] = None,
                        overrides: Optional[Mapping[str, float]] = None) -> Series:
        """Runs one realisation (``src/scene/run.rs::run_realisation``): ``duration`` hours (default the
        scene's), a sample at the start and after every ``sample_every`` hours (the last chunk may be
        shorter). Returns the time series: column name -> numpy array (float64, or int64 for counts), the
        columns of :data:`COLUMNS`. A pure function of its arguments: the same arguments give the same
        arrays bit for bit, in any process."""
        d = self.duration if duration is None else duration
        if isinstance(d, bool) or not isinstance(d, numbers.Real) or not (math.isfinite(d) and d > 0):
            raise _invalid(f"{self.origin}: `duration` = {d!r} must be finite and > 0")
        v = self.variant(variant)
        dt = self.params(v, overrides)["dt"]
        steps_total = round_half_away(float(d) / dt)
        every = max(round_half_away(self.sample_every / dt), 1)
        rows = []
        with self.tissue(v, seed, overrides) as t:
            rows.append(sample(t))
            done = 0
            while done < steps_total:
                k = min(every, steps_total - done)
                t.step(k)
                done += k
                rows.append(sample(t))
        return {
            c: np.array([r[i] for r in rows], dtype=np.float64 if c in FLOAT_COLUMNS else np.int64)
            for i, c in enumerate(COLUMNS)
        }


def sample(t: Tissue) -> Tuple[Any, ...]:
    """One row of a time series (``src/scene/run.rs::sample``), the values of :data:`COLUMNS`: mean G and
    mean |G| over the nodes with A > 0 (summed in node order, as the program sums them), the energies,
    nodes by kind, epithelial cells by state, the epithelial z range, the event counts."""
    g, a = t.curvature()
    s = s_abs = 0.0
    count = 0
    for gj, aj in zip(g.tolist(), a.tolist()):
        if aj > 0.0:
            s += gj
            s_abs += abs(gj)
            count += 1
    c = float(max(count, 1))
    spring, bending = t.energy()
    kinds = t.kinds
    epi = kinds == EPITHELIAL
    by_kind = np.bincount(kinds, minlength=3)
    by_state = np.bincount(t.states[epi], minlength=3)
    z = t.positions[epi, 2]
    z_range = float(z.max() - z.min()) if z.size else 0.0
    ev = t.events()
    return (
        t.time, s / c, s_abs / c, spring, bending, int(by_kind[0]), int(by_kind[1]), int(by_kind[2]),
        int(by_state[0]), int(by_state[1]), int(by_state[2]), z_range, *(int(ev[e]) for e in _EVENTS),
    )


def series_csv(series: Mapping[str, np.ndarray]) -> str:
    """A time series as the program's ``r<k>.csv`` (``src/scene/run.rs::csv``), byte for byte."""
    lines = [",".join(COLUMNS)]
    n = len(series["t"])
    for i in range(n):
        f = []
        for c in COLUMNS:
            x = series[c][i]
            if c == "t":
                f.append(rust_display(x))
            elif c in FLOAT_COLUMNS:
                f.append(rust_e(x))
            else:
                f.append(str(int(x)))
        lines.append(",".join(f))
    return "\n".join(lines) + "\n"


# -- reading, checked like src/scene/file.rs ------------------------------------------------------------------


def _toml() -> Any:
    try:
        import tomllib  # Python 3.11 on

        return tomllib
    except ImportError:
        try:
            import tomli  # type: ignore[import-not-found]

            return tomli
        except ImportError:
            raise ImportError(
                "reading scene files needs tomllib (Python >= 3.11) or the `tomli` package "
                "(pip install tomli)"
            ) from None


def _type_name(v: Any) -> str:
    return {bool: "a boolean", str: "a string", int: "an integer", float: "a float", list: "an array",
            dict: "a table"}.get(type(v), type(v).__name__)


class _Table:
    """A TOML table whose keys are taken one by one and checked; leftovers are unknown keys."""

    def __init__(self, raw: Any, where: str, origin: str):
        if not isinstance(raw, dict):
            raise _invalid(f"{origin}: `{where}` is {_type_name(raw)}, expected a table")
        self.raw, self.where, self.origin = dict(raw), where, origin

    def key(self, k: str) -> str:
        return f"{self.where}.{k}" if self.where else k

    def bad(self, k: str, msg: str) -> Error:
        return _invalid(f"{self.origin}: key `{self.key(k)}` {msg}")

    def take(self, k: str, default: Any = None, required: bool = False) -> Any:
        if k not in self.raw:
            if required:
                raise _invalid(f"{self.origin}: missing key `{self.key(k)}`")
            return default
        return self.raw.pop(k)

    def string(self, k: str, default: Any = None, required: bool = False) -> Any:
        v = self.take(k, default, required)
        if v is not default and not isinstance(v, str):
            raise self.bad(k, f"= {v!r} is {_type_name(v)}, expected a string")
        return v

    def boolean(self, k: str) -> Optional[bool]:
        v = self.take(k)
        if v is not None and not isinstance(v, bool):
            raise self.bad(k, f"= {v!r} is {_type_name(v)}, expected a boolean")
        return v

    def number(self, k: str, default: Any = None, required: bool = False) -> Any:
        v = self.take(k, default, required)
        if v is not default and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise self.bad(k, f"= {v!r} is {_type_name(v)}, expected a number")
        return float(v) if v is not None else v

    def integer(self, k: str, default: Any, bits: int) -> int:
        v = self.take(k, default)
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < 2**bits:
            raise self.bad(k, f"= {v!r} must be an integer in [0, 2^{bits})")
        return v

    def table(self, k: str) -> "_Table":
        return _Table(self.take(k, {}), self.key(k), self.origin)

    def done(self) -> None:
        if self.raw:
            k = next(iter(self.raw))
            raise _invalid(f"{self.origin}: unknown key `{self.key(k)}`")


def _apply_params(p: Params, values: Mapping[str, Any], ctx: str) -> None:
    """Sets every key (``src/scene/file.rs::apply_params``): in alphabetical order, keys refused because
    of another one (``cycle_max`` below the current ``cycle_min``) are retried until a pass sets nothing
    more; then the first key still refused is the error."""
    left = sorted(values.items())
    while left:
        kept, first = [], None
        for k, v in left:
            if isinstance(v, bool) or not isinstance(v, numbers.Real):
                raise _invalid(f"{ctx}: key `{k}` = {v!r} is {_type_name(v)}, expected a number")
            try:
                p[k] = float(v)
            except Error as e:
                kept.append((k, v))
                if first is None:
                    first = Error(e.status, f"{ctx}: key `{k}`: {e.message}", e.status_name)
        if len(kept) == len(left):
            assert first is not None
            raise first
        left = kept


def _method(base: Tuple[str, float], name: Optional[str], tol: Optional[float], ctx: str) -> Tuple[str, float]:
    """``method`` and ``tolerance`` over ``base`` (a tolerance alone retunes the base method)."""
    if name is None and tol is None:
        return base
    m = base[0] if name is None else name
    t = 0.0 if tol is None else tol
    if m in FIXED_METHODS:
        if t != 0.0:
            raise _invalid(f"{ctx}: method \"{m}\" has no tolerance: `tolerance` = {t} must be 0")
    elif m in ADAPTIVE_METHODS:
        if not (math.isfinite(t) and t > 0):
            raise _invalid(f"{ctx}: method \"{m}\": `tolerance` = {rust_display(t)} must be finite and > 0")
    else:
        known = ", ".join(f'"{x}"' for x in FIXED_METHODS + ADAPTIVE_METHODS)
        raise _invalid(f"{ctx}: unknown method \"{m}\" (known: {known})")
    return (m, float(t))


def _turnover(base: Dict[str, Any], tb: _Table) -> Dict[str, Any]:
    out = dict(base)
    p = tb.string("proliferation")
    if p is not None:
        if p not in PROLIFERATION:
            raise tb.bad("proliferation", f'= "{p}": expected "off", "all" or "by_region"')
        out["proliferation"] = p
    for k in ("renewal", "anoikis", "density_death"):
        v = tb.boolean(k)
        if v is not None:
            out[k] = v
    tb.done()
    return out


def _constraints(base: Dict[str, bool], tb: _Table) -> Dict[str, bool]:
    out = dict(base)
    for k in ("z_anchor", "pin"):
        v = tb.boolean(k)
        if v is not None:
            out[k] = v
    tb.done()
    return out


def _params_table(tb: _Table) -> Dict[str, Any]:
    out = dict(tb.raw)
    tb.raw.clear()
    return out


def _parse(raw: Any, origin: str) -> Scene:
    top = _Table(raw, "", origin)
    name = top.string("name", required=True)
    description = top.string("description", "")

    lat = _Table(top.take("lattice", required=True), "lattice", origin)
    size = lat.take("size", required=True)
    if (not isinstance(size, list) or len(size) != 4
            or any(isinstance(x, bool) or not isinstance(x, int) or not 0 <= x < 2**32 for x in size)):
        raise lat.bad("size", f"= {size!r} must be four integers [Nx, Ny, Nz, Ng] in [0, 2^32)")
    nx, ny, nz, ng = size
    if nx == 0:
        raise lat.bad("size", "`nx` = 0: the lattice needs at least one column")
    if ny == 0 or ny % 2:
        raise lat.bad("size", f"`ny` = {ny} must be even and > 0")
    if nz < 2:
        raise lat.bad("size", f"`nz` = {nz} must be >= 2")
    perturb = lat.take("perturb", [0.0, 0.0, 0.0])
    if (not isinstance(perturb, list) or len(perturb) != 3
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in perturb)):
        raise lat.bad("perturb", f"= {perturb!r} must be three numbers")
    for d, a in enumerate(perturb):
        if not (math.isfinite(a) and a >= 0):
            raise lat.bad("perturb", f"`perturb[{d}]` = {a} must be finite and >= 0")
    lat.done()

    run = _Table(top.take("run", required=True), "run", origin)
    duration = run.number("duration", required=True)
    realisations = run.integer("realisations", 1, 32)
    seed = run.integer("seed", 1, 64)
    sample_every = run.number("sample_every", 0.01)
    frame_every = run.number("frame_every", 0.0)
    run_method = run.string("method")
    run_tol = run.number("tolerance")
    run.done()
    for k, v in (("duration", duration), ("sample_every", sample_every)):
        if not (math.isfinite(v) and v > 0):
            raise run.bad(k, f"= {rust_display(v)} must be finite and > 0")
    if not (math.isfinite(frame_every) and frame_every >= 0):
        raise run.bad("frame_every", f"= {rust_display(frame_every)} must be >= 0")
    if realisations == 0:
        raise run.bad("realisations", "= 0 must be >= 1")
    method = _method(("euler", 0.0), run_method, run_tol, f"{origin}: keys `run.method`, `run.tolerance`")

    base = Params()
    _apply_params(base, _params_table(top.table("params")), f"{origin}: [params]")
    turnover = _turnover(dict(proliferation="off", renewal=False, anoikis=False, density_death=False),
                         top.table("turnover"))
    constraints = _constraints(dict(z_anchor=False, pin=False), top.table("constraints"))
    raw_variants = top.table("variants")
    measure = top.table("measure")
    raw_migration = measure.take("migration")
    measure.done()
    top.done()

    def variant(vname: str, params: Params, tv: Dict[str, Any], cv: Dict[str, bool],
                m: Tuple[str, float]) -> Variant:
        return Variant(name=vname, params=tuple(params.items()), method=m[0], tolerance=m[1], **tv, **cv)

    variants: List[Variant] = []
    if not raw_variants.raw:
        variants.append(variant(name, base, turnover, constraints, method))
    for vname in sorted(raw_variants.raw):  # the program's BTreeMap order
        vt = _Table(raw_variants.raw[vname], f"variants.{vname}", origin)
        ctx = f"{origin}: [variants.{vname}]"
        p = Params(base)
        _apply_params(p, _params_table(vt.table("params")), ctx)
        vm = _method(method, vt.string("method"), vt.number("tolerance"), f"{ctx}: keys `method`, `tolerance`")
        tv = _turnover(turnover, vt.table("turnover"))
        cv = _constraints(constraints, vt.table("constraints"))
        vt.done()
        variants.append(variant(vname, p, tv, cv, vm))
    for v in variants:
        dt = v.params_dict()["dt"]
        if dt > sample_every:
            raise _invalid(
                f"{origin}: variant `{v.name}`: `dt` = {rust_display(dt)} exceeds `run.sample_every` = "
                f"{rust_display(sample_every)}"
            )
    migration = None
    if raw_migration is not None:
        mt = _Table(raw_migration, "measure.migration", origin)
        m_from = mt.number("from", 120.0)
        m_track = mt.number("track_every", 0.1)
        m_bin = mt.number("speed_bin", 1.0)
        mt.done()
        mctx = f"{origin}: [measure.migration]"
        for k, v in (("track_every", m_track), ("speed_bin", m_bin)):
            if not (math.isfinite(v) and v > 0):
                raise _invalid(f"{mctx}: key `{k}` = {rust_display(v)} must be finite and > 0")
        if not (math.isfinite(m_from) and m_from >= 0):
            raise _invalid(f"{mctx}: key `from` = {rust_display(m_from)} must be finite and >= 0")
        for v in variants:
            dt = v.params_dict()["dt"]
            track, samp = round(m_track / dt), round(sample_every / dt)
            if track < 1 or abs(track * dt - m_track) > 1e-9 * m_track or samp % track != 0:
                raise _invalid(
                    f"{mctx}: key `track_every` = {rust_display(m_track)}: must be a multiple of `dt` = "
                    f"{rust_display(dt)} (variant `{v.name}`) that divides `run.sample_every` = "
                    f"{rust_display(sample_every)}"
                )
        migration = (m_from, m_track, m_bin)
    return Scene(
        name=name, description=description, size=(nx, ny, nz, ng), perturb=tuple(float(a) for a in perturb),
        duration=duration, realisations=realisations, seed=seed, sample_every=sample_every,
        frame_every=frame_every, method=method[0], tolerance=method[1], variants=tuple(variants),
        migration=migration, origin=origin,
    )


__all__ = ["COLUMNS", "Scene", "Series", "Variant", "sample", "series_csv"]
