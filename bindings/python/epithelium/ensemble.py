"""Ensembles of realisations and parameter sweeps on Dask (``dask.distributed``).

    from epithelium import ensemble
    e = ensemble.run("scenes/relaxation.toml", realisations=20)           # a local cluster
    e = ensemble.run("scenes/relaxation.toml", sweep={"alpha": [1.01, 1.5, 2.0]},
                     client="tcp://scheduler:8786")                       # any scheduler
    s = e.summary("mean_abs_G")[0]                                        # point 0: t, mean, lo, hi
    e.write("out/ensemble")                                               # summary.csv, r<k>.csv

Every task is one realisation: the scene (plain data), a variant, the parameter overrides of one sweep
point and a seed, run in the worker process through the C library by :meth:`Scene.run_realisation`. It
returns that realisation's time series (numpy arrays) and is a pure function of its inputs, so a task run
twice (a retry, a lost worker) gives the same arrays bit for bit, and an ensemble on a cluster equals the
same runs done serially. The results are gathered in submission order, whatever order they finish in.

Realisation ``k`` uses seed ``seed + k`` (the scene's ``run.seed`` by default), as ``epithelium run``
does, and every variant and sweep point sees the same seeds. The summary per point and time is the mean
over realisations and the 95% confidence interval of the mean with Student's t, the definition of
``src/scene/run.rs::mean_ci`` (its t table, its summation order), so :meth:`Ensemble.summary_csv` of an
ensemble without a sweep is byte for byte the ``summary.csv`` of ``epithelium run`` with the same seeds.

Fault tolerance: tasks are submitted with ``retries`` (a task that raises is re-run up to that many times),
and the scheduler re-runs the tasks of a worker that is lost (its process died, its machine went away) on
the remaining workers, up to ``distributed.scheduler.allowed-failures`` times (3 by default) per task. A
realisation the library refuses (``epithelium.Error``: a numerical blow-up at some sweep point) is not a
fault but a result of its inputs: the task returns it as a :class:`Failure`, and ``errors`` decides
("raise", the default, or "skip" to summarise the realisations that ran).

Dask is needed only here, and only when the ensemble is run on a cluster (``serial=True`` runs in this
process without it): ``pip install "dask[distributed]"`` (``pip install "./bindings/python[ensemble]"``
also brings matplotlib for the figure).

The command ``python -m epithelium.ensemble SCENE.toml --out DIR`` runs a scene's ensemble and writes
``summary.csv``, one ``r<k>.csv`` per realisation and ``curvature.png``; ``--help`` lists its options.
"""

from __future__ import annotations

import itertools
import math
import numbers
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _lib
from ._format import rust_display, rust_e
from .scene import COLUMNS, Scene, Series, Variant, series_csv

#: Columns summarised by :meth:`Ensemble.summary_csv` (and the program's ``summary.csv``).
SUMMARY_HEADER = "t,mean_abs_G,mean_abs_G_lo,mean_abs_G_hi,mean_G,mean_G_lo,mean_G_hi,epithelial"

@dataclass(frozen=True)
class Failure:
    """A realisation the library refused (``epithelium.Error``: e.g. ``EPI_ERR_NUMERICAL``, a step that
    would move a node too far). It is the outcome of the task's inputs, as deterministic as a time
    series, so it is returned rather than raised: Dask's ``retries`` would only repeat it."""

    point: str
    seed: int
    status: int
    status_name: str
    message: str

    def error(self) -> _lib.Error:
        return _lib.Error(self.status, f"realisation of `{self.point}` with seed {self.seed}: {self.message}",
                          self.status_name)


#: A task: ``task(scene, variant, overrides, seed, duration) -> series or Failure``; a pure function.
Task = Callable[[Scene, Variant, Tuple[Tuple[str, float], ...], int, float], Union[Series, Failure]]


def realisation(scene: Scene, variant: Variant, overrides: Tuple[Tuple[str, float], ...], seed: int,
                duration: float) -> Union[Series, Failure]:
    """One task: realisation ``seed`` of ``variant`` with the parameter ``overrides`` for ``duration``
    hours (:meth:`Scene.run_realisation`): its time series, or the :class:`Failure` the library reported
    (naming the sweep point and the seed). Other exceptions (out of memory, a lost library) are raised,
    for Dask to retry."""
    try:
        return scene.run_realisation(variant, seed=seed, duration=duration, overrides=dict(overrides))
    except _lib.Error as e:
        return Failure(_label(variant.name, overrides), int(seed), e.status, e.status_name, e.message)


# -- the interval -----------------------------------------------------------------------------------------------

_T975 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
    2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
    2.052, 2.048, 2.045, 2.042,
)


def t975(df: int) -> float:
    """The 0.975 quantile of Student's t with ``df`` degrees of freedom, as ``src/scene/run.rs`` tabulates
    it (three decimals up to 30, then ``1.960 + 2.5 / df``; NaN for 0)."""
    if df == 0:
        return math.nan
    if df <= 30:
        return _T975[df - 1]
    return 1.960 + 2.5 / df


def mean_ci(x: Any) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per column of ``x`` (realisations x times): the mean and the 95% confidence interval of the mean
    (Student t): ``mean -+ t975(n - 1) sqrt(s^2 / n)`` with the sample variance ``s^2`` (divisor
    ``n - 1``); a point for one realisation, NaN for none. Sums run over the realisations in order, as in
    ``src/scene/run.rs::mean_ci``, so the values are the program's bit for bit."""
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    n = a.shape[0]
    if n == 0:
        nan = np.full(a.shape[1], np.nan)
        return nan, nan.copy(), nan.copy()
    s = a[0].copy()
    for row in a[1:]:
        s = s + row
    m = s / float(n)
    if n == 1:
        return m, m.copy(), m.copy()
    v = (a[0] - m) * (a[0] - m)
    for row in a[1:]:
        v = v + (row - m) * (row - m)
    var = v / float(n - 1)
    half = t975(n - 1) * np.sqrt(var / float(n))
    return m, m - half, m + half


# -- points, results --------------------------------------------------------------------------------------------


def _label(variant: str, overrides: Iterable[Tuple[str, float]]) -> str:
    o = list(overrides)
    if not o:
        return variant
    return variant + "[" + ";".join(f"{k}={rust_display(v)}" for k, v in o) + "]"


@dataclass(frozen=True)
class Point:
    """One point of an ensemble: a variant of the scene and the parameter overrides of a sweep point."""

    variant: str
    overrides: Tuple[Tuple[str, float], ...] = ()

    @property
    def label(self) -> str:
        """``variant`` or ``variant[alpha=1.5;beta=2]``."""
        return _label(self.variant, self.overrides)


@dataclass(frozen=True, eq=False)
class Summary:
    """Mean and 95% interval over the realisations of one column at one point, per sample time."""

    t: np.ndarray
    mean: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


class Ensemble:
    """The gathered results: per point (:attr:`points`), per column, an array of realisations x samples
    (:meth:`series`); realisation ``k`` has seed :attr:`seeds` ``[k]``. With ``errors="skip"``, the
    realisations the library refused are listed in :attr:`failures` and left out of their point's
    series and summary (:meth:`seeds_of` tells which remain)."""

    def __init__(self, scene: Scene, points: List[Point], seeds: List[int], duration: float,
                 results: List[List[Union[Series, Failure]]]):
        self.scene, self.points, self.seeds, self.duration = scene, points, seeds, duration
        self._raw = results  # [point][realisation] -> column -> (samples,), or a Failure
        #: The realisations that failed (``errors="skip"``), in point then seed order.
        self.failures: List[Failure] = [r for rs in results for r in rs if isinstance(r, Failure)]

    def realisation(self, point: int, k: int) -> Series:
        """The time series of realisation ``k`` at point ``point``."""
        r = self._raw[point][k]
        if isinstance(r, Failure):
            raise r.error()
        return r

    def seeds_of(self, point: int) -> List[int]:
        """The seeds of the realisations of ``point`` that ran (all of :attr:`seeds` unless some failed)."""
        return [s for s, r in zip(self.seeds, self._raw[point]) if not isinstance(r, Failure)]

    def series(self, point: int, column: str) -> np.ndarray:
        """``column`` at ``point``: an array realisations x samples (the shortest realisation's length;
        0 x 0 when every realisation of the point failed)."""
        if column not in COLUMNS:
            raise _lib.invalid(f"Ensemble.series: unknown column `{column}` (known: {', '.join(COLUMNS)})")
        rs = [r for r in self._raw[point] if not isinstance(r, Failure)]
        if not rs:
            return np.zeros((0, 0), dtype=np.float64)
        rows = min(len(r["t"]) for r in rs)
        return np.stack([r[column][:rows] for r in rs])

    def summary(self, column: str = "mean_abs_G") -> List[Summary]:
        """Per point: the sample times (of realisation 0) and the mean and 95% interval of ``column``."""
        out = []
        for i in range(len(self.points)):
            m, lo, hi = mean_ci(self.series(i, column).astype(np.float64))
            t = self.series(i, "t")
            out.append(Summary(t[0] if len(t) else np.zeros(0), m, lo, hi))
        return out

    def summary_csv(self) -> str:
        """The summary as the program's ``summary.csv`` (``src/scene/run.rs::write_summary``): per point
        and time, mean |G| and mean G with their intervals and the mean epithelial count. With a sweep,
        one column per swept parameter follows ``variant``."""
        swept = list(dict.fromkeys(k for p in self.points for k, _ in p.overrides))
        lines = [",".join(["variant", *swept, SUMMARY_HEADER])]
        for i, p in enumerate(self.points):
            o = dict(p.overrides)
            cols = [p.variant, *(rust_display(o[k]) if k in o else "" for k in swept)]
            if not self.seeds_of(i):
                continue
            t = self.series(i, "t")[0]
            a, al, ah = mean_ci(self.series(i, "mean_abs_G"))
            g, gl, gh = mean_ci(self.series(i, "mean_G"))
            e = self.series(i, "epithelial").astype(np.float64)
            es = e[0].copy()
            for row in e[1:]:
                es = es + row
            em = es / float(e.shape[0])
            for j in range(len(t)):
                lines.append(",".join(cols + [rust_display(t[j])] + [
                    rust_e(x[j]) for x in (a, al, ah, g, gl, gh)] + [rust_display(em[j])]))
        return "\n".join(lines) + "\n"

    def write(self, out: Union[str, Path]) -> Path:
        """Writes ``summary.csv`` and ``<point label>/r<k>.csv`` (the program's layout: ``<variant>/r<k>.csv``
        without a sweep) into ``out``; returns ``out``."""
        d = Path(out)
        for i, p in enumerate(self.points):
            pd = d / p.label
            pd.mkdir(parents=True, exist_ok=True)
            for k, r in enumerate(self._raw[i]):
                if not isinstance(r, Failure):
                    (pd / f"r{k}.csv").write_text(series_csv(r))
        (d / "summary.csv").write_text(self.summary_csv())
        return d

    def figure(self, path: Union[str, Path]) -> Path:
        """``curvature.png`` as the program draws it, with matplotlib: per point the mean over realisations
        of mean |G| (log scale) and of mean G, each with its 95% interval, against time."""
        try:
            from matplotlib.figure import Figure
        except ImportError:
            raise ImportError("the ensemble figure needs matplotlib: pip install matplotlib") from None
        fig = Figure(figsize=(16, 6), dpi=100)
        ax_abs, ax_g = fig.subplots(1, 2)
        n = len(self.seeds)
        for p, s_abs, s_g in zip(self.points, self.summary("mean_abs_G"), self.summary("mean_G")):
            if not len(s_abs.t):
                continue  # every realisation of this point failed
            # A log axis needs positive values: the flat lattice has |G| = 0; floor at 1e-16 as the program.
            floor = 1e-16
            line, = ax_abs.plot(s_abs.t, np.maximum(s_abs.mean, floor), label=p.label)
            ax_abs.fill_between(s_abs.t, np.maximum(s_abs.lo, floor), np.maximum(s_abs.hi, floor),
                                color=line.get_color(), alpha=0.25, linewidth=0)
            line, = ax_g.plot(s_g.t, s_g.mean, label=p.label)
            ax_g.fill_between(s_g.t, s_g.lo, s_g.hi, color=line.get_color(), alpha=0.25, linewidth=0)
        ax_abs.set_yscale("log")
        # The interval of a spread ensemble reaches below 0: show a decade under the lowest mean rather
        # than down to the floor.
        means = np.concatenate([s.mean for s in self.summary("mean_abs_G")])
        pos = means[np.isfinite(means) & (means > 0)]
        if pos.size:
            ax_abs.set_ylim(bottom=pos.min() / 10)
        ax_abs.set_title(f"{self.scene.name}: mean |G| over {n} realisations (95% CI)")
        ax_abs.set_ylabel(r"mean$_j$ |G$_j$|")
        ax_g.set_title(f"{self.scene.name}: mean point curvature G-bar (95% CI)")
        ax_g.set_ylabel(r"mean$_j$ G$_j$")
        for ax in (ax_abs, ax_g):
            ax.set_xlabel("time (h)")
            ax.set_xlim(0, self.duration)
            ax.grid(True, alpha=0.3)
            ax.legend()
        fig.tight_layout()
        fig.savefig(str(path))
        return Path(path)


# -- running ----------------------------------------------------------------------------------------------------


def _sweep_points(scene: Scene, variants: Optional[Sequence[str]],
                  sweep: Optional[Mapping[str, Sequence[float]]]) -> List[Point]:
    if variants is None:
        names = [v.name for v in scene.variants]
    elif isinstance(variants, str):
        names = [variants]
    else:
        names = list(variants)
    if not names:
        raise _lib.invalid("ensemble.run: `variants` is empty")
    for n in names:
        scene.variant(n)  # raises naming the known variants
    grid: List[Tuple[Tuple[str, float], ...]] = [()]
    if sweep:
        if not isinstance(sweep, Mapping):
            raise _lib.invalid(f"ensemble.run: `sweep` = {sweep!r} must map parameter names to lists of values")
        axes = []
        for k, vals in sweep.items():
            if isinstance(vals, (str, bytes)) or not isinstance(vals, Iterable):
                raise _lib.invalid(f"ensemble.run: `sweep[{k!r}]` = {vals!r} is not a list of values")
            vals = list(vals)
            if not vals:
                raise _lib.invalid(f"ensemble.run: `sweep[{k!r}]` is empty")
            for x in vals:
                if isinstance(x, bool) or not isinstance(x, numbers.Real):
                    raise _lib.invalid(f"ensemble.run: `sweep[{k!r}]` has {x!r}, not a number")
            axes.append([(k, float(x)) for x in vals])
        grid = [tuple(c) for c in itertools.product(*axes)]
    points = [Point(n, o) for n in names for o in grid]
    if len(set(points)) != len(points):
        raise _lib.invalid("ensemble.run: the sweep has a value twice (every point must be distinct)")
    for p in points:  # every parameter set is checked here, before anything runs
        scene.params(p.variant, dict(p.overrides))
    return points


def _seeds(scene: Scene, realisations: Optional[int], seed: Optional[int],
           seeds: Optional[Sequence[int]]) -> List[int]:
    if seeds is not None:
        if realisations is not None or seed is not None:
            raise _lib.invalid("ensemble.run: give `seeds`, or `realisations` and `seed`, not both")
        out = list(seeds)
    else:
        n = scene.realisations if realisations is None else realisations
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
            raise _lib.invalid(f"ensemble.run: `realisations` = {n!r} must be an integer >= 1")
        s0 = scene.seed if seed is None else seed
        if isinstance(s0, bool) or not isinstance(s0, numbers.Integral):
            raise _lib.invalid(f"ensemble.run: `seed` = {s0!r} is not an integer")
        out = [int(s0) + k for k in range(int(n))]
    if not out:
        raise _lib.invalid("ensemble.run: `seeds` is empty")
    for s in out:
        if isinstance(s, bool) or not isinstance(s, numbers.Integral) or not 0 <= s < 2**64:
            raise _lib.invalid(f"ensemble.run: seed {s!r} must be an integer in [0, 2^64)")
    if len(set(out)) != len(out):
        dup = next(s for s in out if out.count(s) > 1)
        raise _lib.invalid(f"ensemble.run: seed {dup} appears twice: every realisation needs its own seed")
    return [int(s) for s in out]


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise ImportError(
            "epithelium.ensemble on a cluster needs dask.distributed: pip install \"dask[distributed]\" "
            "(or run with serial=True)"
        ) from None
    return distributed


def run(
    scene: Union[str, Path, Scene],
    *,
    realisations: Optional[int] = None,
    seed: Optional[int] = None,
    seeds: Optional[Sequence[int]] = None,
    duration: Optional[float] = None,
    variants: Optional[Sequence[str]] = None,
    sweep: Optional[Mapping[str, Sequence[float]]] = None,
    client: Any = None,
    serial: bool = False,
    retries: int = 3,
    workers: Optional[int] = None,
    memory_limit: str = "2GiB",
    task: Task = realisation,
    errors: str = "raise",
    progress: bool = False,
) -> Ensemble:
    """Runs an ensemble: every variant of ``variants`` (default: all of the scene's) at every point of
    the grid ``sweep`` (parameter name -> values; the cartesian product of all of them), each with every
    seed, as one task each.

    ``scene``: a scene file or a :class:`Scene`. ``realisations`` and ``seed`` (default the scene's)
    give the seeds ``seed + k``; or ``seeds`` lists them. ``duration``: hours (default the scene's).

    Where the tasks run: ``serial=True`` in this process, one after the other (no Dask needed);
    otherwise on ``client``: ``None`` starts a local cluster of ``workers`` processes (default one per
    core, at most one per task; one thread each, ``memory_limit`` each) on 127.0.0.1 for this call;
    a string is a scheduler address (``"tcp://host:8786"``) to connect to; a
    ``distributed.Client`` is used as it is. ``retries``: how many times a task that raised is re-run
    (a lost worker's tasks are re-run by the scheduler in any case). ``task``: the function run per
    realisation (default :func:`realisation`; it must be a pure function of its arguments, importable
    or picklable). ``errors``: what to do with realisations the library refused (a :class:`Failure`,
    e.g. a numerical blow-up at one sweep point): ``"raise"`` (after all have run) an
    :class:`epithelium.Error` naming the first and how many failed, or ``"skip"``: list them in
    :attr:`Ensemble.failures` and summarise the others. ``progress``: print a line to stderr as
    realisations finish.

    Everything is checked before a task starts: variant names, sweep names and values (through the
    library), seeds, duration."""
    if not isinstance(scene, Scene):
        scene = Scene.load(scene)
    d = scene.duration if duration is None else duration
    if isinstance(d, bool) or not isinstance(d, numbers.Real) or not (math.isfinite(d) and d > 0):
        raise _lib.invalid(f"ensemble.run: `duration` = {d!r} must be finite and > 0")
    d = float(d)
    if isinstance(retries, bool) or not isinstance(retries, numbers.Integral) or retries < 0:
        raise _lib.invalid(f"ensemble.run: `retries` = {retries!r} must be an integer >= 0")
    if errors not in ("raise", "skip"):
        raise _lib.invalid(f"ensemble.run: `errors` = {errors!r} must be \"raise\" or \"skip\"")
    points = _sweep_points(scene, variants, sweep)
    seed_list = _seeds(scene, realisations, seed, seeds)
    jobs = [(scene, scene.variant(p.variant), p.overrides, s, d) for p in points for s in seed_list]
    if serial:
        if client is not None:
            raise _lib.invalid("ensemble.run: `serial=True` runs in this process: give no `client`")
        results = []
        for i, j in enumerate(jobs):
            results.append(task(*j))
            if progress:
                _progress(i + 1, len(jobs))
    else:
        results = _run_on_dask(jobs, client, task, int(retries), workers, memory_limit, progress)
    n = len(seed_list)
    grouped = [list(results[i * n:(i + 1) * n]) for i in range(len(points))]
    e = Ensemble(scene, points, seed_list, d, grouped)
    if e.failures and errors == "raise":
        f = e.failures[0]
        raise _lib.Error(f.status, f"{len(e.failures)} of {len(jobs)} realisations failed (errors=\"skip\" "
                         f"keeps the others); the first: {f.error().message}", f.status_name)
    return e


def _progress(done: int, total: int) -> None:
    print(f"  {done}/{total} realisations done", file=sys.stderr, flush=True)


def _run_on_dask(jobs: List[Tuple[Any, ...]], client: Any, task: Task, retries: int,
                 workers: Optional[int], memory_limit: str, progress: bool) -> List[Series]:
    distributed = _distributed()
    own: List[Any] = []  # what this call started, closed at the end (client first)
    try:
        if client is None:
            n = workers if workers is not None else min(os.cpu_count() or 1, len(jobs))
            if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
                raise _lib.invalid(f"ensemble.run: `workers` = {n!r} must be an integer >= 1")
            cluster = distributed.LocalCluster(
                n_workers=int(n), threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address=None, memory_limit=memory_limit,
            )
            own.append(cluster)
            client = distributed.Client(cluster)
            own.append(client)
        elif isinstance(client, str):
            client = distributed.Client(client, timeout="60s")
            own.append(client)
        elif not isinstance(client, distributed.Client):
            raise _lib.invalid(
                f"ensemble.run: `client` = {client!r} must be None (a local cluster), a scheduler address "
                "or a distributed.Client"
            )
        futures = [client.submit(task, *j, pure=True, retries=retries) for j in jobs]
        if progress:
            for i, _ in enumerate(distributed.as_completed(futures)):
                _progress(i + 1, len(futures))
        return client.gather(futures)
    finally:
        for x in reversed(own):
            x.close()


# -- the command ------------------------------------------------------------------------------------------------


def _sweep_arg(text: str) -> Tuple[str, List[float]]:
    name, sep, values = text.partition("=")
    if not sep or not name or not values:
        raise ValueError(f"`--sweep {text}`: expected NAME=V1,V2,...")
    try:
        return name, [float(v) for v in values.split(",")]
    except ValueError:
        raise ValueError(f"`--sweep {text}`: the values must be numbers") from None


def _e4(x: float) -> str:
    """``x`` as Rust's ``{:.4e}`` (``1.5738e-2``), the program's summary line."""
    m, _, e = f"{x:.4e}".partition("e")
    return f"{m}e{int(e)}" if e else m


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m epithelium.ensemble SCENE.toml --out DIR [options]``: runs the ensemble of a scene
    and writes ``DIR/summary.csv``, ``DIR/<point>/r<k>.csv`` and ``DIR/curvature.png``."""
    import argparse

    ap = argparse.ArgumentParser(
        prog="python -m epithelium.ensemble",
        description="Runs the realisations (and a parameter sweep) of a scene on Dask and writes "
        "summary.csv (mean and 95%% interval per time point, as `epithelium run`), one r<k>.csv per "
        "realisation and curvature.png (matplotlib).",
    )
    ap.add_argument("scene", help="a scene file, e.g. scenes/relaxation.toml")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--realisations", type=int, help="realisations per point (default: the scene's)")
    ap.add_argument("--seed", type=int, help="seed of realisation 0; realisation k uses seed + k")
    ap.add_argument("--duration", type=float, help="hours (default: the scene's)")
    ap.add_argument("--variant", action="append", help="run only this variant (repeatable)")
    ap.add_argument("--sweep", action="append", default=[], metavar="NAME=V1,V2,...",
                    help="sweep a parameter over values (repeatable: the grid of all of them)")
    ap.add_argument("--scheduler", help="address of a Dask scheduler (default: a local cluster)")
    ap.add_argument("--workers", type=int, help="processes of the local cluster (default: one per core)")
    ap.add_argument("--serial", action="store_true", help="run in this process, without Dask")
    ap.add_argument("--no-figure", action="store_true", help="do not draw curvature.png")
    ap.add_argument("--skip-failed", action="store_true",
                    help="summarise the realisations that ran when the library refuses some (default: fail)")
    a = ap.parse_args(argv)
    try:
        sweep = dict(_sweep_arg(s) for s in a.sweep)
    except ValueError as e:
        ap.error(str(e))
    start = time.perf_counter()
    try:
        e = run(a.scene, realisations=a.realisations, seed=a.seed, duration=a.duration, variants=a.variant,
                sweep=sweep or None, client=a.scheduler, serial=a.serial, workers=a.workers,
                errors="skip" if a.skip_failed else "raise", progress=True)
    except (_lib.Error, ImportError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    wall = time.perf_counter() - start
    out = e.write(a.out)
    if not a.no_figure:
        e.figure(out / "curvature.png")
    where = "in this process" if a.serial else (f"on {a.scheduler}" if a.scheduler else "on a local cluster")
    failed = f" ({len(e.failures)} failed)" if e.failures else ""
    print(f"ran {len(e.points) * len(e.seeds)} realisations of `{e.scene.name}` {where} in {wall:.1f} s{failed}")
    for f in e.failures:
        print(f"failed: {f.error()}", file=sys.stderr)
    for i, (p, s) in enumerate(zip(e.points, e.summary("mean_abs_G"))):
        if not len(s.t):
            print(f"{p.label}: every realisation failed")
            continue
        ran = len(e.seeds_of(i))
        of = f" ({ran} of {len(e.seeds)} realisations)" if ran < len(e.seeds) else ""
        print(f"{p.label}{of}: mean |G| {_e4(s.mean[0])} at t = {rust_display(s.t[0])}, {_e4(s.mean[-1])} at "
              f"t = {rust_display(s.t[-1])} (95% interval [{_e4(s.lo[-1])}, {_e4(s.hi[-1])}])")
    print(f"wrote {out / 'summary.csv'}" + ("" if a.no_figure else f" and {out / 'curvature.png'}"))
    return 0


__all__ = ["Ensemble", "Failure", "Point", "Summary", "main", "mean_ci", "realisation", "run", "t975"]

if __name__ == "__main__":
    # Run the package's own module, not this __main__ copy, so that the tasks sent to the workers are
    # `epithelium.ensemble.realisation` (imported there by name), not functions of `__main__`.
    from epithelium import ensemble as _ensemble

    sys.exit(_ensemble.main())
