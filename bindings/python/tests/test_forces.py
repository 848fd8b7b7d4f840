"""User forces through the ctypes callback, the abort path, model energies against forces by finite
differences, and determinism."""

import numpy as np
import pytest

import epithelium as epi
from conftest import min_image

F_USER = np.array([0.3, 0.2, -0.1])


def constant(x, kinds, t):
    return np.tile(F_USER, (len(x), 1))


def test_resting_lattice_feels_no_model_force(resting):
    assert np.abs(resting.forces()).max() < 1e-10


def test_user_force_moves_a_resting_lattice_by_dt_over_nu_f_per_step(resting):
    t = resting
    dt, nu = 0.001, 2.0
    seen = []

    def force(x, kinds, time):
        assert x.shape == (len(t_len), 3) and x.dtype == np.float64
        assert kinds.dtype == np.int32 and np.array_equal(kinds, k0)
        seen.append(time)
        return constant(x, kinds, time)

    t_len, k0 = range(len(t)), t.kinds
    fid = t.add_force(force)
    x0 = t.positions
    for s in range(1, 4):
        t.step(1)
        d = min_image(t.positions - x0, t.box)
        assert np.allclose(d, s * dt / nu * F_USER, rtol=0, atol=1e-12), s
    assert seen == pytest.approx([0.0, 0.001, 0.002], abs=1e-15)  # once per step, at the step's start
    assert t.time == pytest.approx(3 * dt, abs=1e-15)
    # a user force is not part of forces()
    assert np.abs(t.forces()).max() < 1e-10
    # two forces add; removing one leaves the other
    fid2 = t.add_force(constant)
    assert fid2 != fid
    x1 = t.positions
    t.step(1)
    assert np.allclose(min_image(t.positions - x1, t.box), 2 * dt / nu * F_USER, atol=1e-12)
    t.remove_force(fid)
    x2 = t.positions
    t.step(1)
    assert np.allclose(min_image(t.positions - x2, t.box), dt / nu * F_USER, atol=1e-12)
    t.remove_force(fid2)
    x3 = t.positions
    t.step(2)
    assert np.allclose(min_image(t.positions - x3, t.box), 0, atol=1e-12)
    with pytest.raises(epi.Error):
        t.remove_force(fid2)


def test_user_force_adds_to_model_forces_on_a_perturbed_tissue(perturbed):
    """One step with and without a user force differ by exactly dt/nu F_user (same connectivity)."""
    x0 = perturbed.positions
    with epi.Tissue.lattice(8, 10, 2, 1, perturb=(0.25, 0.25, 0.25), seed=1) as twin:
        rng = np.random.default_rng(0)
        f = rng.normal(size=x0.shape) * 0.5
        twin.add_force(lambda x, k, t: f)
        perturbed.step(1)
        twin.step(1)
        d = min_image(twin.positions - perturbed.positions, perturbed.box)
        assert np.allclose(d, 0.001 / 2.0 * f, rtol=0, atol=1e-12)


class Boom(RuntimeError):
    pass


def test_exception_in_user_force_aborts_the_step_and_is_reraised(perturbed):
    t = perturbed
    x0, time0, ev0 = t.positions, t.time, t.events()

    def bad(x, kinds, time):
        raise Boom("no force today")

    fid = t.add_force(bad)
    with pytest.raises(Boom, match="no force today") as info:
        t.step(5)
    notes = getattr(info.value, "__notes__", [])
    if hasattr(BaseException, "add_note"):
        assert any("EPI_ERR_CALLBACK" in n and "epi_tissue_step" in n for n in notes), notes
    assert np.array_equal(t.positions, x0)
    assert t.time == time0
    assert t.events() == ev0
    # the tissue is usable afterwards, and steps like a twin that never had the force
    t.remove_force(fid)
    t.step(3)
    with epi.Tissue.lattice(8, 10, 2, 1, perturb=(0.25, 0.25, 0.25), seed=1) as twin:
        twin.step(3)
        assert np.array_equal(t.positions, twin.positions)


def test_exception_on_a_later_step_keeps_the_earlier_ones(perturbed):
    t = perturbed
    calls = []

    def third_fails(x, kinds, time):
        calls.append(time)
        if len(calls) == 3:
            raise KeyError("third")
        return np.zeros_like(x)

    t.add_force(third_fails)
    with pytest.raises(KeyError):
        t.step(10)
    assert len(calls) == 3
    assert t.time == pytest.approx(0.002, abs=1e-15)
    with epi.Tissue.lattice(8, 10, 2, 1, perturb=(0.25, 0.25, 0.25), seed=1) as twin:
        twin.step(2)
        assert np.array_equal(t.positions, twin.positions)


def test_wrong_shape_from_user_force_aborts(resting):
    x0 = resting.positions
    resting.add_force(lambda x, k, t: np.zeros((len(x), 2)))
    with pytest.raises(epi.Error, match=r"returned an array of shape \(320, 2\), expected \(320, 3\)"):
        resting.step(1)
    assert np.array_equal(resting.positions, x0) and resting.time == 0.0


def test_non_finite_user_force_is_a_numerical_error(resting):
    x0 = resting.positions
    resting.add_force(lambda x, k, t: np.full_like(x, np.nan))
    with pytest.raises(epi.Error) as info:
        resting.step(1)
    assert info.value.status_name == "EPI_ERR_NUMERICAL", info.value
    assert np.array_equal(resting.positions, x0) and resting.time == 0.0


@pytest.mark.parametrize("seed", [1, 7])
def test_forces_are_minus_the_gradient_of_the_energy(seed):
    """Central differences of U_s + U_b on the current connectivity match forces() on cells."""
    with epi.Tissue.lattice(8, 10, 2, 1, perturb=(0.25, 0.25, 0.25), seed=seed) as t:
        t.step(5)  # off the initial state, with connectivity updates behind it
        x0 = t.positions
        f = t.forces()
        k = t.kinds
        rng = np.random.default_rng(seed)
        epithelial = rng.choice(np.flatnonzero(k == epi.EPITHELIAL), 4, replace=False)
        stromal = rng.choice(np.flatnonzero(k == epi.STROMAL), 2, replace=False)
        h = 1e-6
        for i in [*epithelial, *stromal]:
            for d in range(3):
                y = x0.copy()
                y[i, d] += h
                t.set_positions(y)
                up = sum(t.energy())
                y[i, d] -= 2 * h
                t.set_positions(y)
                down = sum(t.energy())
                fd = -(up - down) / (2 * h)
                assert fd == pytest.approx(f[i, d], rel=1e-5, abs=1e-5), (i, d, k[i])
        t.set_positions(x0)
        assert np.array_equal(t.forces(), f)


def test_bending_energy_is_beta_sum_abs_g_to_alpha(perturbed):
    g, a = perturbed.curvature()
    on = a > 0
    expect = 4.0 * np.sum(np.abs(g[on]) ** 1.01)
    assert perturbed.energy()[1] == pytest.approx(expect, rel=1e-12)


def run(seed, steps=30, perturb=0.25):
    with epi.Tissue.lattice(8, 10, 2, 1, perturb=(perturb,) * 3, seed=seed) as t:
        start = t.positions
        t.step(steps)
        return start, t.positions, t.energy(), t.edges(), t.events()


def test_same_seed_same_run_bit_for_bit():
    a, b = run(3), run(3)
    for u, v in zip(a, b):
        if isinstance(u, np.ndarray):
            assert np.array_equal(u, v)
        else:
            assert u == v
    c = run(4)
    assert not np.array_equal(a[0], c[0])
    assert not np.array_equal(a[1], c[1])


def test_same_seed_same_turnover():
    def go(seed):
        with epi.Tissue.lattice(8, 10, 2, 1, perturb=(0.1,) * 3, params={"cycle_min": 0.05, "cycle_max": 0.1}, seed=seed) as t:
            t.set_option("proliferation", 1)
            t.step(15)
            return t.positions, t.ids, t.ages, t.events()

    a, b = go(5), go(5)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2])
    assert a[3] == b[3] and a[3]["divisions"] > 0


def test_a_user_force_cannot_call_back_into_its_tissue(perturbed):
    t = perturbed
    x0 = t.positions
    for reenter in (lambda: t.positions, lambda: t.remove_force(0), lambda: t.step(1), t.close):

        def force(x, kinds, time, reenter=reenter):
            assert "stepping" in repr(t)
            reenter()
            return np.zeros_like(x)

        fid = t.add_force(force)
        with pytest.raises(epi.Error, match="the tissue is stepping: a user force must not call back"):
            t.step(1)
        t.remove_force(fid)
        assert not t.closed and t.time == 0.0 and np.array_equal(t.positions, x0)
