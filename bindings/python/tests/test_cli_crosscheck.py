"""The relaxation scene through the command-line program and the same steps through Python give identical
samples: mean |G| over the nodes with A > 0, and the spring and bending energies, compared as printed."""

import csv
import math
import os
import subprocess
from decimal import Decimal
from pathlib import Path

import pytest

import epithelium as epi
from conftest import REPO, RELAXATION

SCENE = REPO / "scenes" / "relaxation.toml"
DURATION = 0.05  # h


def scene():
    """The lattice, seed, sampling interval and parameters of scenes/relaxation.toml (read with tomllib
    where Python has it, 3.11 on; else the values the file had when this test was written)."""
    try:
        import tomllib
    except ImportError:  # Python < 3.11
        return dict(size=[8, 10, 2, 1], perturb=[0.25] * 3, seed=1, sample_every=0.01, params=RELAXATION)
    with open(SCENE, "rb") as f:
        s = tomllib.load(f)
    assert set(s.get("variants", {})) <= {"relaxation"}, "the test replicates a scene of one variant"
    assert s.get("turnover", {}).get("proliferation", "off") == "off" and not s.get("constraints")
    return dict(
        size=s["lattice"]["size"],
        perturb=s["lattice"].get("perturb", [0.0] * 3),
        seed=s["run"].get("seed", 1),
        sample_every=s["run"]["sample_every"],
        params=s.get("params", {}),
    )


def cli() -> Path:
    """The command-line program built beside the library in use (or the repository's release build)."""
    lib = epi.library_path().resolve()
    for d in (lib.parent, REPO / "target" / "release"):
        exe = d / "epithelium"
        if exe.is_file() and os.access(exe, os.X_OK):
            return exe
    pytest.fail(f"no `epithelium` program beside {lib} or in {REPO}/target/release: run `cargo build --release`")


def rust_e(x: float) -> str:
    """``x`` formatted like Rust's ``{:e}`` for f64: the shortest round-trip digits, ``d.ddde-N``."""
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    sign = "-" if math.copysign(1.0, x) < 0 else ""
    if x == 0:
        return f"{sign}0e0"
    t = Decimal(repr(abs(x))).as_tuple()  # repr is the shortest round-trip decimal
    digits, exp = list(t.digits), t.exponent
    while len(digits) > 1 and digits[-1] == 0:
        digits.pop()
        exp += 1
    mantissa = str(digits[0]) + ("." + "".join(map(str, digits[1:])) if len(digits) > 1 else "")
    return f"{sign}{mantissa}e{exp + len(digits) - 1}"


def test_rust_e_formatting():
    assert rust_e(0.0) == "0e0"
    assert rust_e(1.0) == "1e0"
    assert rust_e(255.97566405399706) == "2.5597566405399706e2"
    assert rust_e(0.7638998905847951) == "7.638998905847951e-1"
    assert rust_e(-0.001) == "-1e-3"
    assert rust_e(1200.0) == "1.2e3"
    assert rust_e(3.3081022125961e-1) == "3.3081022125961e-1"


def sample(t: epi.Tissue):
    """What ``src/scene/run.rs::sample`` computes, from the arrays: mean |G| over nodes with A > 0, summed
    in node order, and the energies."""
    g, a = t.curvature()
    total, count = 0.0, 0
    for gj, aj in zip(g.tolist(), a.tolist()):
        if aj > 0.0:
            total += abs(gj)
            count += 1
    spring, bending = t.energy()
    k = t.kinds
    return {
        "t": t.time,
        "mean_abs_G": total / max(count, 1),
        "spring_energy": spring,
        "bending_energy": bending,
        "epithelial": int((k == epi.EPITHELIAL).sum()),
        "repairs": t.events()["repairs"],
    }


def test_relaxation_matches_the_command_line_program(tmp_path):
    out = tmp_path / "out"
    r = subprocess.run(
        [
            str(cli()), "run", str(SCENE), "--out", str(out),
            "--realisations", "1", "--duration", str(DURATION), "--no-frames",
        ],
        capture_output=True, text=True, timeout=120,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    with open(out / "relaxation" / "r0.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    sc = scene()
    # what the brief of this check states, so that a changed scene file is noticed
    assert sc["size"] == [8, 10, 2, 1] and sc["perturb"] == [0.25] * 3 and sc["seed"] == 1
    assert sc["sample_every"] == 0.01
    assert len(rows) == round(DURATION / sc["sample_every"]) + 1

    params = epi.Params(sc["params"])
    every = max(round(sc["sample_every"] / params["dt"]), 1)
    # realisation 0 uses the scene's seed + 0
    with epi.Tissue.lattice(*sc["size"], perturb=sc["perturb"], params=params, seed=sc["seed"]) as t:
        samples = [sample(t)]
        for _ in range(len(rows) - 1):
            t.step(every)
            samples.append(sample(t))

    for row, s in zip(rows, samples):
        assert float(row["t"]) == s["t"]
        for col in ("mean_abs_G", "spring_energy", "bending_energy"):
            assert row[col] == rust_e(s[col]), (row["t"], col, row[col], s[col])
            assert float(row[col]) == s[col]
        assert int(row["epithelial"]) == s["epithelial"]
        assert int(row["repairs"]) == s["repairs"]
    # the tissue did relax: the check is not comparing two constants
    assert float(rows[-1]["mean_abs_G"]) < 0.5 * float(rows[0]["mean_abs_G"])
