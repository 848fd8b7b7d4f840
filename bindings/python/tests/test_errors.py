"""Every failing call raises epithelium.Error carrying the status, its name and the library's message, which
names the argument; a failed call changes nothing."""

import math

import numpy as np
import pytest

import epithelium as epi


def raises(status_name, *needles):
    """Context manager: an epi.Error with this status name whose message contains every needle."""

    class _Check:
        def __enter__(self):
            self.cm = pytest.raises(epi.Error)
            self.info = self.cm.__enter__()
            return self.info

        def __exit__(self, *exc):
            handled = self.cm.__exit__(*exc)
            e = self.info.value
            assert e.status_name == status_name, e
            assert e.status == getattr(epi._lib, status_name)
            for n in needles:
                assert n in e.message, (n, e.message)
            assert str(e) == f"{status_name}: {e.message}"
            return handled

    return _Check()


def test_odd_ny_is_refused_naming_ny():
    with raises("EPI_ERR_INVALID_ARGUMENT", "epi_tissue_new_lattice", "`ny` = 9", "even"):
        epi.Tissue.lattice(8, 9, 2, 1)


def test_other_lattice_arguments():
    with raises("EPI_ERR_INVALID_ARGUMENT", "`nz` = 1"):
        epi.Tissue.lattice(8, 10, 1, 1)
    with raises("EPI_ERR_INVALID_ARGUMENT", "`nx` = -1"):
        epi.Tissue.lattice(-1, 10, 2, 1)
    with raises("EPI_ERR_INVALID_ARGUMENT", "`ny` = 2.5", "not an integer"):
        epi.Tissue.lattice(8, 2.5, 2, 1)
    with raises("EPI_ERR_INVALID_ARGUMENT", "`perturb`"):
        epi.Tissue.lattice(8, 10, 2, 1, perturb=(0.1, 0.1))
    with raises("EPI_ERR_INVALID_ARGUMENT", "perturb"):
        epi.Tissue.lattice(8, 10, 2, 1, perturb=(math.nan, 0.0, 0.0))
    with raises("EPI_ERR_INVALID_ARGUMENT", "`seed` = -3"):
        epi.Tissue.lattice(8, 10, 2, 1, seed=-3)


def test_nan_position_is_refused_naming_the_node(resting):
    x = resting.positions
    x[5, 2] = math.nan
    with raises("EPI_ERR_INVALID_ARGUMENT", "epi_tissue_new", "`xyz[17]` (node 5, z)", "NaN"):
        epi.Tissue.from_arrays(x, resting.kinds, resting.box)
    before = resting.positions
    with raises("EPI_ERR_INVALID_ARGUMENT", "epi_tissue_set_positions", "`xyz[17]` (node 5, z)", "NaN"):
        resting.set_positions(x)
    assert np.array_equal(resting.positions, before)  # a failed call changes nothing


def test_from_arrays_refusals(resting):
    x, k, box = resting.positions, resting.kinds, resting.box
    bad = k.copy()
    bad[3] = 7
    with raises("EPI_ERR_INVALID_ARGUMENT", "`kinds[3]` = 7"):
        epi.Tissue.from_arrays(x, bad, box)
    with raises("EPI_ERR_INVALID_ARGUMENT", "`kinds` has shape (319,)"):
        epi.Tissue.from_arrays(x, k[:-1], box)
    with raises("EPI_ERR_INVALID_ARGUMENT", "`kinds` has dtype float64"):
        epi.Tissue.from_arrays(x, k.astype(float), box)
    with raises("EPI_ERR_INVALID_ARGUMENT", "`xyz` has shape (320, 2)"):
        epi.Tissue.from_arrays(x[:, :2], k, box)
    with raises("EPI_ERR_INVALID_ARGUMENT", "`box_x` = -1"):
        epi.Tissue.from_arrays(x, k, (-1.0, box[1]))
    with raises("EPI_ERR_INVALID_ARGUMENT", "`box`"):
        epi.Tissue.from_arrays(x, k, 8.0)
    with raises("EPI_ERR_INVALID_ARGUMENT", "`n` = 0"):
        epi.Tissue.from_arrays(np.zeros((0, 3)), np.zeros(0, dtype=np.int32), box)


def test_unknown_parameter_is_refused_naming_it():
    p = epi.Params()
    with raises("EPI_ERR_INVALID_ARGUMENT", "epi_params_set", "unknown parameter name `bogus`", "known: k,"):
        p["bogus"] = 1.0
    with raises("EPI_ERR_INVALID_ARGUMENT", "epi_params_get", "`bogus`"):
        p["bogus"]
    with raises("EPI_ERR_INVALID_ARGUMENT", "`bogus`"):
        epi.Params(bogus=2.0)
    with raises("EPI_ERR_INVALID_ARGUMENT", "`bogus`"):
        epi.Tissue.lattice(8, 10, 2, 1, params={"bogus": 1.0})
    with raises("EPI_ERR_INVALID_ARGUMENT", "parameter `dt` = 0 must be > 0"):
        p["dt"] = 0.0
    with raises("EPI_ERR_INVALID_ARGUMENT", "parameter `k` = NaN"):
        p["k"] = math.nan
    with raises("EPI_ERR_INVALID_ARGUMENT", "`beta`", "not a number"):
        p["beta"] = "four"
    assert p == epi.Params()  # refused values left nothing behind
    with raises("EPI_ERR_INVALID_ARGUMENT", "`params`"):
        epi.Tissue.lattice(8, 10, 2, 1, params=3)


def test_bad_options(resting):
    with raises("EPI_ERR_INVALID_ARGUMENT", "epi_tissue_set_option", "unknown option name `warp`"):
        resting.set_option("warp", 1)
    with raises("EPI_ERR_INVALID_ARGUMENT", "unknown option name `warp`"):
        resting.get_option("warp")
    with raises("EPI_ERR_INVALID_ARGUMENT", "option `renewal` = 3 must be 0 or 1"):
        resting.set_option("renewal", 3)
    with raises("EPI_ERR_INVALID_ARGUMENT", "option `z_anchor` = NaN is not finite"):
        resting.set_option("z_anchor", math.nan)
    assert resting.get_option("renewal") == 0.0


def test_bad_positions_and_steps(resting):
    with raises("EPI_ERR_INVALID_ARGUMENT", "epi_tissue_set_positions", "`xyz` has shape (10, 3)", "(320, 3)"):
        resting.set_positions(np.zeros((10, 3)))
    with raises("EPI_ERR_INVALID_ARGUMENT", "`nsteps` = -1"):
        resting.step(-1)
    with raises("EPI_ERR_INVALID_ARGUMENT", "`id` = 99"):
        resting.remove_force(99)
    with raises("EPI_ERR_INVALID_ARGUMENT", "`f`", "not callable"):
        resting.add_force(3)
    assert resting.time == 0.0


def test_geometry_error_keeps_connectivity(resting):
    x = resting.positions
    e = resting.edges()
    y = x.copy()
    y[1] = y[0]  # two coincident nodes: no Delaunay triangulation
    resting.set_positions(y)
    with pytest.raises(epi.Error) as info:
        resting.remesh()
    assert info.value.status_name == "EPI_ERR_GEOMETRY" and "epi_tissue_remesh" in info.value.message
    assert np.array_equal(resting.edges(), e)


def test_closed_tissue_raises():
    t = epi.Tissue.lattice(8, 10, 2, 1)
    t.close()
    for call in (
        lambda: len(t),
        lambda: t.positions,
        lambda: t.time,
        lambda: t.step(1),
        lambda: t.energy(),
        lambda: t.edges(),
        lambda: t.set_option("pin", 1),
    ):
        with raises("EPI_ERR_NULL", "the tissue was closed"):
            call()
