"""Scene files read in Python (epithelium.scene): realisations equal, byte for byte, to the time series the
command-line program writes for the same scene and seeds; strict reading; errors naming file and key."""

import pickle
import subprocess

import numpy as np
import pytest

import epithelium as epi
from epithelium._format import round_half_away, rust_display, rust_e
from epithelium.scene import COLUMNS, Scene, series_csv
from conftest import REPO
from test_cli_crosscheck import cli

SCENES = REPO / "scenes"

SMALL = """
name = "small"
[lattice]
size = [4, 4, 2, 1]
perturb = [0.25, 0.25, 0.25]
[run]
duration = 0.03
realisations = 3
seed = 5
sample_every = 0.01
[params]
beta = 4.0
[variants.base]
params = { beta = 0.0 }
[variants.deformable]
"""


def run_cli(scene, out, realisations, duration):
    r = subprocess.run(
        [str(cli()), "run", str(scene), "--out", str(out), "--realisations", str(realisations),
         "--duration", str(duration), "--no-frames"],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.parametrize(
    "name, realisations, duration",
    [("relaxation", 2, 0.05), ("renewing", 1, 0.3), ("migration", 1, 0.2)],
)
def test_realisations_equal_the_programs_csv_files(tmp_path, name, realisations, duration):
    path = SCENES / f"{name}.toml"
    run_cli(path, tmp_path, realisations, duration)
    s = Scene.load(path)
    assert len(s.variants) == (1 if name == "relaxation" else 2)
    divisions = 0
    for v in s.variants:
        for k in range(realisations):
            series = s.run_realisation(v.name, seed=s.seed + k, duration=duration)
            assert list(series) == list(COLUMNS)
            assert series_csv(series) == (tmp_path / v.name / f"r{k}.csv").read_text(), (v.name, k)
            divisions += int(series["divisions"][-1])
    if name == "renewing":
        assert divisions > 0  # the turnover options reached the tissue: cells divided
    if name == "migration":
        fixed = s.variant("fixed")
        assert fixed.pin and fixed.z_anchor and fixed.proliferation == "by_region"


def test_scene_values_and_variants():
    s = Scene.parse(SMALL, "small.toml")
    assert (s.name, s.size, s.perturb, s.duration, s.realisations, s.seed) == (
        "small", (4, 4, 2, 1), (0.25, 0.25, 0.25), 0.03, 3, 5)
    assert [v.name for v in s.variants] == ["base", "deformable"]
    assert s.variant("base").params_dict()["beta"] == 0.0
    assert s.variant("deformable").params_dict()["beta"] == 4.0
    assert s.variant().name == "base" and s.variant(s.variants[1]) is s.variants[1]
    assert s.params("deformable", {"alpha": 1.5})["alpha"] == 1.5
    # a scene is plain data: it pickles (to Dask workers) and compares equal
    assert pickle.loads(pickle.dumps(s)) == s
    # mutually dependent parameters in either order, in the file and in overrides
    s2 = Scene.parse(SMALL.replace("beta = 4.0", "beta = 4.0\ncycle_max = 0.1\ncycle_min = 0.05"), "x.toml")
    p = s2.variant("deformable").params_dict()
    assert (p["cycle_min"], p["cycle_max"]) == (0.05, 0.1)
    assert s.params("base", {"cycle_max": 0.1, "cycle_min": 0.05})["cycle_max"] == 0.1
    one = Scene.parse(SMALL.split("[variants.base]")[0], "one.toml")
    assert [v.name for v in one.variants] == ["small"]


def test_realisation_is_a_pure_function_of_its_arguments():
    s = Scene.parse(SMALL, "small.toml")
    a = s.run_realisation("deformable", seed=7)
    b = s.run_realisation("deformable", seed=7)
    c = s.run_realisation("deformable", seed=8)
    d = s.run_realisation("deformable", seed=7, overrides={"alpha": 1.5})
    assert len(a["t"]) == 4 and a["t"][-1] == pytest.approx(0.03)
    for col in COLUMNS:
        assert a[col].tobytes() == b[col].tobytes(), col
    assert not np.array_equal(a["mean_abs_G"], c["mean_abs_G"])
    assert not np.array_equal(a["mean_abs_G"][1:], d["mean_abs_G"][1:])
    assert a["mean_abs_G"][0] == d["mean_abs_G"][0]  # same initial tissue


MALFORMED = [
    (SMALL.replace("duration = 0.03", "duration = 0.03\ndurration = 3"), "unknown key `run.durration`"),
    (SMALL.replace("duration = 0.03", 'duration = "long"'), "key `run.duration`"),
    (SMALL.replace("duration = 0.03", "duration = -1.0"), "key `run.duration` = -1 must be finite and > 0"),
    (SMALL.replace("beta = 4.0", "beta = -4.0"), "[params]: key `beta`"),
    (SMALL.replace("beta = 4.0", "kappa = 1.0"), "[params]: key `kappa`"),
    (SMALL.replace("[4, 4, 2, 1]", "[4, 5, 2, 1]"), "key `lattice.size` `ny` = 5 must be even"),
    (SMALL.replace("[4, 4, 2, 1]", "[4, 4, 2]"), "key `lattice.size`"),
    (SMALL.replace("realisations = 3", "realisations = 0"), "key `run.realisations` = 0"),
    (SMALL.replace("params = { beta = 0.0 }", "params = { dt = 0.0 }"), "[variants.base]: key `dt`"),
    (SMALL.replace("params = { beta = 0.0 }", "params = { dt = 0.02 }"), "`dt` = 0.02 exceeds `run.sample_every`"),
    (SMALL + '[turnover]\nproliferation = "sometimes"\n', "key `turnover.proliferation`"),
    (SMALL + "[constraints]\npin = 1\n", "key `constraints.pin` = 1 is an integer, expected a boolean"),
    (SMALL.replace("seed = 5", 'seed = 5\nmethod = "rk5"'), 'unknown method "rk5"'),
    (SMALL.replace("seed = 5", 'seed = 5\nmethod = "bs32"'), "`tolerance` = 0 must be finite and > 0"),
    (SMALL.replace("seed = 5", 'seed = 5\nmethod = "rk4"\ntolerance = 1e-4'), "must be 0"),
    (SMALL.replace("params = { beta = 0.0 }", 'params = { beta = 0.0 }\nmethod = "bs32"'),
     "[variants.base]: keys `method`, `tolerance`"),
    (SMALL.replace("name = ", "nom = "), "missing key `name`"),
    (SMALL.replace("[lattice]", "[lattice]\nsize2 = 1"), "unknown key `lattice.size2`"),
    ("name = 'x'\n[lattice\n", "bad.toml"),
]


@pytest.mark.parametrize("text, expected", MALFORMED)
def test_malformed_scenes_name_file_key_and_reason(text, expected):
    with pytest.raises(epi.Error) as e:
        Scene.parse(text, "bad.toml")
    assert e.value.status_name == "EPI_ERR_INVALID_ARGUMENT"
    assert e.value.message.startswith("bad.toml: ") and expected in e.value.message, e.value.message


def test_scene_use_errors(tmp_path):
    s = Scene.parse(SMALL, "small.toml")
    with pytest.raises(epi.Error, match="no variant `fixed` \\(the scene has `base`, `deformable`\\)"):
        s.variant("fixed")
    with pytest.raises(epi.Error, match="parameter overrides: key `alpha`"):
        s.params("base", {"alpha": float("nan")})
    with pytest.raises(epi.Error, match="`duration` = 0 must be finite and > 0"):
        s.run_realisation(duration=0)
    with pytest.raises(epi.Error) as e:
        Scene.load(tmp_path / "missing.toml")
    assert e.value.status_name == "EPI_ERR_IO" and "missing.toml" in e.value.message


def test_errors_pickle_whole():
    e = epi.Error(2, "epi_x: invalid argument: `y` = 3", "EPI_ERR_INVALID_ARGUMENT")
    f = pickle.loads(pickle.dumps(e))
    assert type(f) is epi.Error and (f.status, f.status_name, f.message, str(f)) == (
        e.status, e.status_name, e.message, str(e))


def test_rust_number_formats():
    assert [rust_display(x) for x in (0.0, -0.0, 2.0, 0.01, 1.99, 100.0, 1e-7, 0.30000000000000004)] == [
        "0", "-0", "2", "0.01", "1.99", "100", "0.0000001", "0.30000000000000004"]
    assert [rust_e(x) for x in (0.0, 80.0, 1.5e-2, -0.001, float("nan"))] == ["0e0", "8e1", "1.5e-2", "-1e-3", "NaN"]
    assert [round_half_away(x) for x in (0.5, 1.5, 2.5, 2.4999999999999996, 30.000000000000004)] == [1, 2, 3, 2, 30]
