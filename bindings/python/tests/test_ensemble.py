"""epithelium.ensemble: the summary is the program's (same interval, byte-equal summary.csv); a sweep on a
two-worker local cluster (processes, loopback) equals the same runs done serially, bit for bit; a worker
killed mid-sweep loses nothing; the command writes the CSV files and the figure; Dask stays optional."""

import functools
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest

import epithelium as epi
from epithelium import ensemble
from epithelium.scene import COLUMNS, Scene
from conftest import REPO
from test_scene import SMALL, run_cli

import distributed  # scripts/test.sh installs it: a missing Dask is a failure, not a skip

SWEEP = {"alpha": [1.01, 1.5]}


def small():
    return Scene.parse(SMALL, "small.toml")


def assert_same(a, b):
    """Two ensembles with the same points and seeds, equal bit for bit."""
    assert a.points == b.points and a.seeds == b.seeds
    for i in range(len(a.points)):
        for col in COLUMNS:
            x, y = a.series(i, col), b.series(i, col)
            assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), (a.points[i], col)
    assert a.summary_csv() == b.summary_csv()
    assert a.failures == b.failures


@pytest.fixture(scope="module")
def serial():
    """The sweep of these tests run in this process: 2 variants x 2 alphas x 3 seeds."""
    return ensemble.run(small(), sweep=SWEEP, serial=True)


def test_the_interval_is_the_programs(tmp_path):
    m, lo, hi = ensemble.mean_ci([[1.0, 2.0], [2.0, 2.0], [3.0, 2.0]])
    assert list(m) == [2.0, 2.0] and list(lo)[1] == list(hi)[1] == 2.0
    # s = 1, n = 3: half width t975(2) / sqrt(3) = 4.303 / sqrt(3) on either side
    assert hi[0] - m[0] == pytest.approx(4.303 / math.sqrt(3), rel=1e-14)
    assert m[0] - lo[0] == pytest.approx(4.303 / math.sqrt(3), rel=1e-14)
    assert ensemble.t975(1) == 12.706 and ensemble.t975(19) == 2.093 and ensemble.t975(40) == 1.960 + 2.5 / 40
    # against the program: summary.csv byte for byte (4 realisations of the relaxation scene, 0.05 h)
    run_cli(REPO / "scenes" / "relaxation.toml", tmp_path, 4, 0.05)
    e = ensemble.run(REPO / "scenes" / "relaxation.toml", realisations=4, duration=0.05, serial=True)
    assert e.seeds == [1, 2, 3, 4]
    assert e.summary_csv() == (tmp_path / "summary.csv").read_text()
    s = e.summary("mean_abs_G")[0]
    assert len(s.t) == 6 and np.all(s.lo < s.mean) and np.all(s.mean < s.hi)  # realisations differ
    e.write(tmp_path / "py")
    for k in range(4):
        assert (tmp_path / "py" / "relaxation" / f"r{k}.csv").read_text() == (
            tmp_path / "relaxation" / f"r{k}.csv").read_text()


def test_sweep_points_and_seeds(serial):
    assert [p.label for p in serial.points] == [
        "base[alpha=1.01]", "base[alpha=1.5]", "deformable[alpha=1.01]", "deformable[alpha=1.5]"]
    assert serial.seeds == [5, 6, 7]
    assert serial.series(0, "t").shape == (3, 4)
    # alpha matters where there is bending (beta = 4), not in the base model (beta = 0)
    assert not np.array_equal(serial.series(2, "mean_abs_G"), serial.series(3, "mean_abs_G"))
    assert np.array_equal(serial.series(0, "mean_abs_G"), serial.series(1, "mean_abs_G"))
    lines = serial.summary_csv().splitlines()
    assert lines[0].startswith("variant,alpha,t,mean_abs_G,") and lines[1].startswith("base,1.01,0,")
    assert len(lines) == 1 + 4 * 4


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(variants=["fixed"]), "no variant `fixed`"),
        (dict(sweep={"gamma": [1.0]}), "key `gamma`"),
        (dict(sweep={"alpha": [1.0, float("inf")]}), "key `alpha`"),
        (dict(sweep={"alpha": []}), "`sweep['alpha']` is empty"),
        (dict(sweep={"alpha": "1.5"}), "is not a list of values"),
        (dict(sweep={"alpha": [1.5, 1.5]}), "has a value twice"),
        (dict(seeds=[1, 2, 1]), "seed 1 appears twice"),
        (dict(seeds=[1], realisations=2), "not both"),
        (dict(seeds=[-1]), "seed -1 must be an integer in [0, 2^64)"),
        (dict(realisations=0), "`realisations` = 0 must be an integer >= 1"),
        (dict(duration=-1.0), "`duration` = -1.0 must be finite and > 0"),
        (dict(retries=-1), "`retries` = -1"),
        (dict(client="tcp://127.0.0.1:1", serial=True), "give no `client`"),
        (dict(client=42), "`client` = 42 must be None"),
        (dict(errors="ignore"), "`errors` = 'ignore' must be"),
    ],
)
def test_bad_input_is_refused_before_anything_runs(kwargs, message):
    with pytest.raises(epi.Error) as e:
        ensemble.run(small(), **{"serial": "client" not in kwargs, **kwargs})
    assert message in e.value.message, e.value.message


def test_dask_is_optional(tmp_path):
    """Without Dask importable, the package and a serial ensemble work; a cluster run says what to install."""
    code = (
        "import sys; sys.modules['dask'] = sys.modules['distributed'] = None\n"
        "import epithelium, epithelium.ensemble as en, epithelium.scene as sc\n"
        f"s = sc.Scene.parse({SMALL!r})\n"
        "print(en.run(s, realisations=2, duration=0.01, serial=True).summary('mean_abs_G')[0].mean[-1])\n"
        "try:\n    en.run(s, realisations=2, duration=0.01)\n"
        "except ImportError as e:\n    print(e)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    value, message = r.stdout.splitlines()
    assert float(value) > 0
    assert 'pip install "dask[distributed]"' in message


@pytest.fixture(scope="module")
def client():
    """A local cluster of two worker processes on loopback, one thread and 1 GiB each."""
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
        memory_limit="1GiB",
    )
    c = distributed.Client(cluster)
    c.wait_for_workers(2, timeout=120)
    yield c
    c.close()
    cluster.close()


def test_sweep_on_two_workers_equals_serial(client, serial):
    with distributed.get_task_stream(client) as ts:
        e = ensemble.run(small(), sweep=SWEEP, client=client)
    assert_same(e, serial)
    ran = [t for t in ts.data if t["key"].startswith("realisation-")]
    # twelve tasks, and both worker processes took part
    assert len({t["key"] for t in ran}) == 12
    assert len({t["worker"] for t in ran}) == 2


def test_refused_realisations_are_reported_not_retried(client):
    """alpha = 3 blows up (EPI_ERR_NUMERICAL) for seeds 5 and 7 of the small scene, not for 6: a failure
    is a result of the inputs, returned by the task (Dask's retries would only repeat it)."""
    sweep = {"alpha": [1.01, 3.0]}
    skipped = ensemble.run(small(), sweep=sweep, serial=True, errors="skip")
    assert [(f.point, f.seed, f.status_name) for f in skipped.failures] == [
        ("deformable[alpha=3]", 5, "EPI_ERR_NUMERICAL"), ("deformable[alpha=3]", 7, "EPI_ERR_NUMERICAL")]
    assert skipped.seeds_of(3) == [6] and skipped.seeds_of(2) == [5, 6, 7]
    s = skipped.summary("mean_abs_G")[3]
    assert np.array_equal(s.mean, s.lo) and np.array_equal(s.mean, s.hi)  # one realisation: a point
    assert np.array_equal(s.mean, skipped.realisation(3, 1)["mean_abs_G"])
    with pytest.raises(epi.Error, match="with seed 5: epi_tissue_step: numerical failure"):
        skipped.realisation(3, 0)
    with distributed.get_task_stream(client) as ts:
        with pytest.raises(epi.Error) as e:
            ensemble.run(small(), sweep=sweep, client=client, retries=3)
    assert e.value.status_name == "EPI_ERR_NUMERICAL"
    assert "2 of 12 realisations failed" in e.value.message
    assert "the first: realisation of `deformable[alpha=3]` with seed 5: epi_tissue_step" in e.value.message
    keys = [t["key"] for t in ts.data if t["key"].startswith("realisation-")]
    # Each task ran once: nothing was retried. (At least the 6 tasks of alpha = 3 ran; the scheduler may
    # still hold the results of alpha = 1.01 from the previous test, same inputs, same keys.)
    assert len(set(keys)) >= 6 and len(keys) == len(set(keys)), keys
    assert_same(ensemble.run(small(), sweep=sweep, client=client, errors="skip"), skipped)


def test_command_on_a_scheduler_address(client, serial, tmp_path):
    scene = tmp_path / "small.toml"
    scene.write_text(SMALL)
    out = tmp_path / "out"
    address = client.scheduler.address
    assert address.startswith("tcp://127.0.0.1:")
    r = subprocess.run(
        [sys.executable, "-m", "epithelium.ensemble", str(scene), "--out", str(out), "--sweep", "alpha=1.01,1.5",
         "--scheduler", address],
        capture_output=True, text=True, timeout=300, cwd=tmp_path,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"ran 12 realisations of `small` on {address}" in r.stdout
    assert (out / "summary.csv").read_text() == serial.summary_csv()
    assert (out / "deformable[alpha=1.5]" / "r2.csv").is_file()
    png = (out / "curvature.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.image

    assert matplotlib.image.imread(str(out / "curvature.png")).shape[:2] == (600, 1600)


def kill_first_run(marker, *args):
    """A task that kills its own worker process the first time any worker runs it (the marker file is
    created exclusively, so exactly once), and is :func:`ensemble.realisation` afterwards."""
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return ensemble.realisation(*args)
    os.write(fd, str(os.getpid()).encode())
    os.close(fd)
    os._exit(1)


def gone(pid):
    """True when process ``pid`` no longer exists or is a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def test_a_worker_lost_mid_sweep_loses_no_results(client, serial, tmp_path):
    import cloudpickle

    # the workers cannot import this test module: send the task by value
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    marker = tmp_path / "killed"
    e = ensemble.run(small(), sweep=SWEEP, client=client, task=functools.partial(kill_first_run, str(marker)))
    assert_same(e, serial)
    pid = int(marker.read_text())
    assert pid != os.getpid()
    deadline = time.monotonic() + 60
    while not gone(pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert gone(pid), f"the worker process {pid} that ran the killing task is still alive"
