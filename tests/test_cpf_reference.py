"""The paper's example (section 7) on the monolithic reference, and the lockstep scheme
(integrate_controller + RK4 plant, force held per tick) converging to it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.cpf.model import PAPER_VESSEL
from agents.cpf.reference import paper_example, simulate_reference, simulate_sampled


@pytest.fixture(scope="module")
def example():
    return paper_example(seed=0)


@pytest.fixture(scope="module")
def run600(example):
    return simulate_reference(example, 600.0, sample_period=1.0)


def test_paper_example_setup(example):
    assert example.n == 3 and example.edges == ((0, 1), (1, 2))
    np.testing.assert_allclose([law.R for law in example.laws], [1.0, 4 / 3, 5 / 3])
    np.testing.assert_allclose([law.path.radius for law in example.laws], [30.0, 40.0, 50.0])
    np.testing.assert_allclose(example.eta0, [[60, 0, math.pi / 2], [70, 10, math.pi / 2],
                                              [80, 20, math.pi / 2]])
    np.testing.assert_array_equal(example.nu_r0, 0.0)
    np.testing.assert_array_equal(example.c0[:, 0], 0.0)
    np.testing.assert_allclose(example.c0[:, 1], [0.4, 0.4 * 4 / 3, 0.4 * 5 / 3])
    truth = np.concatenate(((1.0, -1.0), PAPER_VESSEL.phi_u))
    np.testing.assert_allclose(np.abs(example.c0[:, 2:] / truth - 1), 0.3, rtol=1e-12)
    assert len({tuple(np.sign(c[2:] / truth - 1)) for c in example.c0}) > 1  # independent draws
    np.testing.assert_array_equal(paper_example(seed=0).c0, example.c0)


def test_errors_start_at_the_geometric_distance(run600):
    # vessel i starts at (50 + 10 i, 10 (i - 1)) heading north; its path starts at (rho, 0)
    np.testing.assert_allclose(np.linalg.norm(run600.z1[0], axis=1),
                               [30.0, math.hypot(30, 10), math.hypot(30, 20)], rtol=1e-12)


def test_V_c_never_increases(run600):
    assert np.diff(run600.V_c).max() <= 1e-6
    assert run600.V_c[-1] < 0.3 * run600.V_c[0]


def test_vessels_reach_their_circles_on_one_radius(run600):
    late = run600.t >= 300.0
    z1 = np.linalg.norm(run600.z1, axis=2)
    assert z1[late].max() < 0.25          # measured 0.153 (periodic, see report)
    assert z1[-1].max() < 0.2             # measured 0.128
    assert np.abs(run600.z1[late][:, :, 2]).max() < 0.015  # heading, measured 0.0114
    assert np.abs(run600.theta[late]).max() < 0.03         # measured 0.0131
    assert np.abs(run600.zeta[late]).max() < 0.003         # measured 0.00105
    # equal xi means the three sit on one radius: compare their actual polar angles
    angles = np.arctan2(run600.eta[-1, :, 1], run600.eta[-1, :, 0])
    assert np.abs(np.angle(np.exp(1j * (angles - angles[0])))).max() < 0.01
    radii = np.hypot(run600.eta[-1, :, 0], run600.eta[-1, :, 1])
    np.testing.assert_allclose(radii, [30.0, 40.0, 50.0], atol=0.2)


def test_current_estimates_converge(run600):
    np.testing.assert_allclose(run600.c[-1, :, 2:4], np.tile((1.0, -1.0), (3, 1)), atol=0.005)
    np.testing.assert_allclose(run600.c[300, :, 2:4], np.tile((1.0, -1.0), (3, 1)), atol=0.012)


def test_lockstep_scheme_converges_to_the_reference_at_first_order(example):
    reference = simulate_reference(example, 60.0, sample_period=1.0)
    errors = {}
    for h in (0.02, 0.01):
        sampled = simulate_sampled(example, 60.0, h, sample_period=1.0)
        np.testing.assert_allclose(sampled.t, reference.t)
        errors[h] = np.abs(sampled.eta[:, :, :2] - reference.eta[:, :, :2]).max()
        xi_error = np.abs(sampled.xi - reference.xi).max()
        assert xi_error < 8 * h  # measured 4.1 h
    assert errors[0.01] < 0.35  # metres, measured 0.23 over 60 s of a 30 m transient
    assert 1.6 < errors[0.02] / errors[0.01] < 2.8  # measured 2.2
