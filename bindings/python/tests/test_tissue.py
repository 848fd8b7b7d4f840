"""Construction, counts, the arrays and their consistency between calls, parameters, options, events and
the handle's lifetime."""

import gc
import math
import weakref

import numpy as np
import pytest

import epithelium as epi
from conftest import RELAXATION


def test_library_is_abi_1():
    assert epi.EPI_ABI_VERSION == 1
    assert epi.abi_version() == epi.EPI_ABI_VERSION
    assert epi.library_version() == epi.__version__
    assert epi.library_path().name == "libepithelium.so"


def test_lattice_counts(resting):
    t = resting
    assert len(t) == 320 and t.len() == 320
    k = t.kinds
    assert k.dtype == np.int32 and k.shape == (320,)
    assert (k == epi.EPITHELIAL).sum() == 80
    assert (k == epi.STROMAL).sum() == 80
    assert (k == epi.GHOST).sum() == 160
    assert t.time == 0.0
    bx, by = t.box
    assert bx == 8.0 and by == pytest.approx(10 * math.sqrt(3) / 2, rel=1e-15)
    assert t.ids.dtype == np.uint64 and list(t.ids) == list(range(320))
    assert t.positions.shape == (320, 3) and t.positions.dtype == np.float64
    assert t.states.shape == (320,) and t.ages.shape == (320,)
    assert set(np.unique(t.states[k != epi.GHOST])) <= {epi.PROLIFERATIVE, epi.DIFFERENTIATED}
    assert t.events() == {
        "divisions": 0,
        "apoptosis_onsets": 0,
        "apoptotic_removals": 0,
        "anoikis_removals": 0,
        "rebuilds": 0,
        "repairs": 0,
    }


def test_lattice_layers_and_box(resting):
    x = resting.positions
    k = resting.kinds
    bx, by = resting.box
    assert (x[:, 0] >= 0).all() and (x[:, 0] < bx).all()
    assert (x[:, 1] >= 0).all() and (x[:, 1] < by).all()
    # layers from the bottom: ghost, stromal, epithelial, ghost
    z = {kind: x[k == kind, 2] for kind in (epi.GHOST, epi.STROMAL, epi.EPITHELIAL)}
    assert z[epi.STROMAL].max() < z[epi.EPITHELIAL].min()
    assert z[epi.GHOST].min() < z[epi.STROMAL].min() and z[epi.GHOST].max() > z[epi.EPITHELIAL].max()


def test_arrays_match_between_calls_and_are_copies(perturbed):
    t = perturbed
    for name in ("positions", "kinds", "ids", "states", "ages"):
        a, b = getattr(t, name), getattr(t, name)
        assert np.array_equal(a, b), name
        a[...] = 0  # a copy: the tissue does not change
        assert np.array_equal(getattr(t, name), b), name
    for name in ("edges", "edge_shifts", "surface", "forces"):
        a, b = getattr(t, name)(), getattr(t, name)()
        assert np.array_equal(a, b), name
    g1, a1 = t.curvature()
    g2, a2 = t.curvature()
    assert np.array_equal(g1, g2) and np.array_equal(a1, a2)
    assert t.energy() == t.energy()


def test_connectivity_shapes(perturbed):
    t = perturbed
    n = len(t)
    e, s, tri = t.edges(), t.edge_shifts(), t.surface()
    assert e.ndim == 2 and e.shape[1] == 2 and e.dtype == np.uint32 and len(e) > n
    assert s.shape == e.shape and s.dtype == np.int32
    assert (e[:, 0] <= e[:, 1]).all() and (e < n).all()
    assert [tuple(p) for p in e] == sorted(tuple(p) for p in e)
    assert set(np.unique(s)) <= {-1, 0, 1}
    # the epithelial surface: triangles of epithelial nodes, covering each of the 80 cells
    assert tri.ndim == 2 and tri.shape[1] == 3 and len(tri) > 0
    k = t.kinds
    assert (k[tri] == epi.EPITHELIAL).all()
    assert len(np.unique(tri)) == 80
    g, a = t.curvature()
    assert ((a > 0) == (k == epi.EPITHELIAL)).all()
    assert (g[a == 0] == 0).all()
    # A_i is one third of the summed areas of the node's S^E triangles (minimum-image geometry), and every
    # triangle's normal (v1 - v0) x (v2 - v0) points away from the stroma (up, on this nearly flat sheet)
    x = t.positions
    box = np.array([*t.box, np.inf])
    u, v = x[tri[:, 1]] - x[tri[:, 0]], x[tri[:, 2]] - x[tri[:, 0]]
    u[:, :2] -= box[:2] * np.round(u[:, :2] / box[:2])
    v[:, :2] -= box[:2] * np.round(v[:, :2] / box[:2])
    nrm = np.cross(u, v)
    expect = np.zeros(n)
    for j in range(3):
        np.add.at(expect, tri[:, j], 0.5 * np.linalg.norm(nrm, axis=1) / 3)
    assert np.allclose(a, expect, rtol=1e-12, atol=1e-14)
    assert (nrm[:, 2] > 0).all()


def test_from_arrays_round_trip(perturbed):
    x, k, box = perturbed.positions, perturbed.kinds, perturbed.box
    with epi.Tissue.from_arrays(x, k, box, params=RELAXATION, seed=1) as u:
        assert len(u) == len(x)
        assert np.array_equal(u.positions, x)
        assert np.array_equal(u.kinds, k)
        assert u.box == box
        assert list(u.ids) == list(range(len(x)))
        assert np.array_equal(u.edges(), perturbed.edges())
        assert u.energy() == perturbed.energy()
        assert np.array_equal(u.forces(), perturbed.forces())
    # lists and other integer dtypes are accepted too
    with epi.Tissue.from_arrays(x.tolist(), k.astype(np.int64).tolist(), list(box)) as u:
        assert np.array_equal(u.kinds, k)


def test_params_is_dict_like():
    p = epi.Params()
    names = epi.param_names()
    assert list(p) == names == p.keys()
    assert len(p) == len(names) == 26
    for n in ("k", "p_same", "p_diff", "nu", "cutoff", "k_ghost", "alpha", "beta", "dt", "division_separation"):
        assert n in p
    assert "bogus" not in p and 3 not in p
    assert p["k"] == 20.0 and p["beta"] == 4.0 and p["dt"] == 0.001
    p["beta"] = 0.0
    assert p["beta"] == 0.0
    assert p.get("bogus", 7) == 7 and p.get("beta") == 0.0
    q = epi.Params(beta=1.5, dt=0.002)
    assert (q["beta"], q["dt"], q["k"]) == (1.5, 0.002, 20.0)
    assert epi.Params({"k": 3}) ["k"] == 3.0
    c = q.copy()
    c["k"] = 1.0
    assert q["k"] == 20.0 and c["beta"] == 1.5
    assert dict(q) == q.to_dict() and q == q.to_dict() and q != epi.Params()
    assert "beta=1.5" in repr(q)
    with pytest.raises(TypeError):
        del p["k"]


def test_params_reach_the_tissue():
    # beta = 0 switches bending off; a dict of overrides is accepted
    with epi.Tissue.lattice(8, 10, 2, 1, perturb=(0.2, 0.2, 0.2), params={"beta": 0.0}, seed=4) as t:
        assert t.energy()[1] == 0.0
    with epi.Tissue.lattice(8, 10, 2, 1, perturb=(0.2, 0.2, 0.2), params=epi.Params(beta=8.0), seed=4) as t2:
        with epi.Tissue.lattice(8, 10, 2, 1, perturb=(0.2, 0.2, 0.2), seed=4) as t4:
            assert t2.energy()[1] == pytest.approx(2 * t4.energy()[1], rel=1e-12)
            assert t2.energy()[0] == t4.energy()[0]
    # dt: one step advances time by dt
    with epi.Tissue.lattice(8, 10, 2, 1, params=epi.Params(dt=0.004)) as t:
        t.step(1)
        assert t.time == pytest.approx(0.004, rel=1e-15)


def test_options(resting):
    t = resting
    for name in ("proliferation", "renewal", "anoikis", "density_death", "z_anchor", "pin"):
        assert t.get_option(name) == 0.0
    assert math.isnan(t.get_option("pin_height"))
    t.set_option("z_anchor", 1)
    assert t.get_option("z_anchor") == 1.0
    t.set_option("proliferation", 2)
    assert t.get_option("proliferation") == 2.0
    t.set_option("pin_height", 1.25)
    assert t.get_option("pin") == 1.0 and t.get_option("pin_height") == 1.25
    t.set_option("pin", 0)
    assert math.isnan(t.get_option("pin_height"))


def test_remesh_keeps_a_delaunay_connectivity(perturbed):
    e = perturbed.edges()
    perturbed.remesh()
    assert np.array_equal(perturbed.edges(), e)  # nothing moved: the same triangulation
    perturbed.step(20)
    perturbed.remesh()
    assert perturbed.events()["rebuilds"] >= 0
    assert len(perturbed.edges()) > len(perturbed)


def test_turnover_runs_and_counts_events():
    with epi.Tissue.lattice(8, 10, 2, 1, perturb=(0.1, 0.1, 0.1), params={"cycle_min": 0.05, "cycle_max": 0.1}, seed=2) as t:
        t.set_option("proliferation", 1)
        t.step(20)
        ev = t.events()
        assert ev["divisions"] > 0
        assert len(t) == 320 + ev["divisions"] - ev["apoptotic_removals"] - ev["anoikis_removals"]
        assert len(t.ids) == len(t) and len(np.unique(t.ids)) == len(t)
        assert (t.ages >= 0).all()


def test_context_manager_and_del_free_the_handle():
    with epi.Tissue.lattice(8, 10, 2, 1) as t:
        assert not t.closed
    assert t.closed
    assert "closed" in repr(t)
    t.close()  # idempotent
    u = epi.Tissue.lattice(8, 10, 2, 1)
    u.add_force(lambda x, k, tt: np.zeros_like(x))
    r = weakref.ref(u)
    del u
    gc.collect()
    assert r() is None  # no reference cycle through the callback keeps a tissue alive
    with pytest.raises(TypeError):
        epi.Tissue(None)


def test_methods_by_name_and_refusals(resting):
    assert resting.method == ("euler", 0.0)
    resting.set_method("bs32", 1e-5)
    assert resting.method == ("bs32", 1e-5)
    with pytest.raises(epi.Error, match='unknown method "rk5"'):
        resting.set_method("rk5")
    with pytest.raises(epi.Error, match="must be finite and > 0"):
        resting.set_method("capped_euler", float("nan"))
    assert resting.method == ("bs32", 1e-5)
    x0 = resting.positions
    resting.set_method("rk4")
    resting.step(3)
    # The exact lattice feels no force: RK4 keeps it at rest as Euler does.
    assert np.abs(resting.positions - x0).max() < 1e-12 and resting.time == pytest.approx(0.003)
