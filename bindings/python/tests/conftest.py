"""Shared fixtures. The tests use the installed ``epithelium`` package and whatever library it finds
(``EPITHELIUM_LIB``, next to the package, or the repository's target/release or target/debug)."""

from pathlib import Path

import numpy as np
import pytest

import epithelium as epi

#: The repository these tests belong to (bindings/python/tests/ -> the root).
REPO = Path(__file__).resolve().parents[3]

#: The parameters of scenes/relaxation.toml (the defaults of MODEL.md, named there for the record).
RELAXATION = dict(k=20.0, nu=2.0, beta=4.0, alpha=1.01, dt=0.001)


@pytest.fixture
def resting():
    """The unperturbed [8, 10, 2, 1] lattice, default parameters."""
    with epi.Tissue.lattice(8, 10, 2, 1) as t:
        yield t


@pytest.fixture
def perturbed():
    """The relaxation experiment's initial tissue: [8, 10, 2, 1], U(-1/4, 1/4) on each axis, seed 1."""
    with epi.Tissue.lattice(8, 10, 2, 1, perturb=(0.25, 0.25, 0.25), params=RELAXATION, seed=1) as t:
        yield t


def min_image(d, box):
    """Displacements ``d`` (n, 3) reduced to the nearest periodic image in x and y."""
    d = np.array(d, dtype=float)
    for a in range(2):
        d[:, a] -= box[a] * np.round(d[:, a] / box[a])
    return d
