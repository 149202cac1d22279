"""The CPF law against its Lyapunov derivation (docs/cpf-law.md).

The strong checks: along the continuous closed loop (plant eq. 5 written out here, not taken
from the library), the time derivative of V3 computed by finite differences equals eq. 19,
and for a fleet the derivative of V_c equals eq. 23. The paper's printed forms (tildes in
eq. 18 and in sigma, V_i without estimation terms) fail the same checks.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from agents.cpf.fleet import CpfFleet
from agents.cpf.law import (
    CpfGains,
    CpfLaw,
    composite_Vc,
    cooperation_error,
    estimate_signs,
    initial_estimates,
    lyapunov_V3,
)
from agents.cpf.model import PAPER_VESSEL, VesselParameters
from agents.errors import ControllerSettingsError
from agents.graph import topology_edges
from agents.paths import Circle, lawnmower

from cpf_arrays import evaluate, integrate

PAPER_GAINS = CpfGains(K1=(0.0375,) * 3, K2=(200.0,) * 3, Sigma=(1e-3, 1e-3, 0.0),
                       Gamma=(50.0, 100.0, 100.0, 100.0), e=0.1, b=1.0, d=0.01, v_L=0.4)
SKEW = np.array(((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 0.0)))


def rotation(psi: float) -> np.ndarray:
    return np.array(((math.cos(psi), -math.sin(psi), 0.0), (math.sin(psi), math.cos(psi), 0.0),
                     (0.0, 0.0, 1.0)))


def plant_field(eta, nu_r, tau, nu_c, p: VesselParameters):
    """Eq. 5 written out component by component."""
    u, v, r = nu_r
    eta_dot = rotation(eta[2]) @ nu_r + np.array((nu_c[0], nu_c[1], 0.0))
    coriolis = np.array((-p.m_v * r * v, p.m_u * r * u, 0.0))
    damping = np.array((
        p.X_u * u + p.X_uu * abs(u) * u,
        p.Y_uv * u * v + p.Y_ur * u * r,
        p.N_r * r + p.N_rr * abs(r) * r,
    ))
    return eta_dot, (tau - coriolis + damping) / np.array((p.m_u, p.m_v, p.I_r))


class Errors:
    """z1, z2 and the auxiliary functions of section 5, computed here from their definitions."""

    def __init__(self, law: CpfLaw, eta, nu_r, c):
        g = law.gains
        self.v_d = law.R * g.v_L
        self.nu_hat = np.array((c[2], c[3], 0.0))
        self.eta_d, self.eta_d1, self.eta_d2 = law.path.evaluate(c[0])
        self.J = rotation(eta[2])
        difference = eta - self.eta_d
        difference[2] = (difference[2] + math.pi) % (2 * math.pi) - math.pi
        self.z1 = self.J.T @ difference
        alpha = -self.J.T @ (self.nu_hat - self.eta_d1 * self.v_d) - np.diag(g.K1) @ self.z1
        self.z2 = nu_r - alpha
        M = law.model.M
        self.rho = self.J @ (self.z1 + np.diag(g.K1) @ M @ self.z2)
        u, v, r = nu_r
        phi_u_regressor = np.array(((abs(u) * u, 0, 0, 0), (0, u * v, u * r, 0), (0, 0, 0, abs(r) * r)))
        self.pi = phi_u_regressor.T @ self.z2
        alpha_g = np.diag(g.K1) @ self.J.T @ self.eta_d1 + self.J.T @ self.eta_d2 * self.v_d
        self.mu = -self.eta_d1 @ self.J @ self.z1 - alpha_g @ M @ self.z2
        self.zeta = c[1] - self.v_d
        self.r = r
        self.law = law
        self.nu_r = nu_r

    def sigma(self, current_term: np.ndarray, current_rate: np.ndarray) -> np.ndarray:
        """sigma of section 5 with the given current quantity (hat, or the printed tilde)."""
        K1 = np.diag(self.law.gains.K1)
        J, r = self.J, self.r
        return (-K1 @ (self.nu_r - r * SKEW @ self.z1 + J.T @ current_term)
                + r * SKEW @ J.T @ (current_term - self.eta_d1 * self.v_d) - J.T @ current_rate)


def V3_of(law: CpfLaw, eta, nu_r, c, nu_c, phi_u, with_estimates: bool = True) -> float:
    errors = Errors(law, eta, nu_r, c)
    value = 0.5 * errors.z1 @ errors.z1 + 0.5 * errors.z2 @ law.model.M @ errors.z2
    if with_estimates:
        value += 0.5 * np.sum((nu_c - c[2:4]) ** 2 / law.gains.Sigma[:2])
        value += 0.5 * np.sum((phi_u - c[4:8]) ** 2 / law.gains.Gamma)
    return value


def directional_derivative(V, x: np.ndarray, f: np.ndarray, eps: float = 1e-4) -> float:
    """d/ds V(x + s f) at s = 0: central differences, Richardson-extrapolated (O(eps^4))."""
    def central(h):
        return (V(x + h * f) - V(x - h * f)) / (2 * h)
    return (4 * central(eps / 2) - central(eps)) / 3


def random_gains(rng) -> CpfGains:
    return CpfGains(
        K1=rng.uniform(0.02, 0.5, 3), K2=rng.uniform(50, 300, 3),
        Sigma=(*rng.uniform(1e-3, 1e-1, 2), 0.0), Gamma=rng.uniform(10, 200, 4),
        e=rng.uniform(0.05, 1), b=rng.uniform(0.5, 2), d=rng.uniform(0.005, 0.1),
        v_L=rng.uniform(0.2, 1.0),
    )


def random_vessel(rng) -> VesselParameters:
    scale = rng.uniform(0.6, 1.4, 9)
    return VesselParameters(*(np.array([getattr(PAPER_VESSEL, f) for f in (
        "m_u", "m_v", "I_r", "X_u", "X_uu", "Y_uv", "Y_ur", "N_r", "N_rr")]) * scale))


PATHS = [Circle(30.0), Circle(12.0, center=(5.0, -8.0), clockwise=True, start_angle=1.0),
         lawnmower((0.0, 0.0), 0.3, 40.0, 10.0, 4)]


def random_state(rng, law: CpfLaw, true_phi_u):
    gamma = rng.uniform(0.5, 150.0)
    eta_d = law.path.evaluate(gamma)[0]
    eta = eta_d + np.array((*rng.uniform(-5, 5, 2), rng.uniform(-0.8, 0.8)))
    eta[2] += 2 * math.pi * rng.integers(-2, 3)  # the heading error is an angle difference
    nu_r = np.array((rng.uniform(-2, 2), rng.uniform(-1, 1), rng.uniform(-0.3, 0.3)))
    c = np.concatenate((
        (gamma, law.v_d + rng.normal(0, 0.3)), rng.uniform(-1.5, 1.5, 2),
        true_phi_u * rng.uniform(0.5, 1.5, 4),
    ))
    return eta, nu_r, c


def closed_loop(law, vessel, nu_c, x, neighbour_xi=(), tau_change=None, rate_sign=1.0):
    """[eta_dot, nu_r_dot, c_dot] of one vessel; optional printed-law modifications."""
    eta, nu_r, c = x[:3], x[3:6], x[6:]
    evaluation = evaluate(law, eta, nu_r, c, neighbour_xi)
    tau = evaluation.tau if tau_change is None else evaluation.tau + tau_change(eta, nu_r, c)
    eta_dot, nu_r_dot = plant_field(eta, nu_r, tau, nu_c, vessel)
    c_dot = evaluation.c_dot.copy()
    c_dot[2:] *= rate_sign
    return np.concatenate((eta_dot, nu_r_dot, c_dot))


CASES = [(seed, path) for seed in range(8) for path in range(len(PATHS))]


@pytest.mark.parametrize("seed, path_index", CASES)
def test_V3_derivative_is_eq_19(seed, path_index):
    rng = np.random.default_rng(seed)
    vessel = random_vessel(rng)
    law = CpfLaw(PATHS[path_index], R=rng.uniform(0.5, 2.0), gains=random_gains(rng),
                 model=vessel.nominal())
    nu_c = rng.uniform(-1.5, 1.5, 2)
    eta, nu_r, c = random_state(rng, law, vessel.phi_u)
    x = np.concatenate((eta, nu_r, c))
    f = closed_loop(law, vessel, nu_c, x, neighbour_xi=rng.uniform(0, 50, 2))
    dV3 = directional_derivative(lambda y: V3_of(law, y[:3], y[3:6], y[6:], nu_c, vessel.phi_u), x, f)

    errors = Errors(law, eta, nu_r, c)
    g = law.gains
    terms = (-errors.z1 @ (g.K1 * errors.z1), -errors.z2 @ (g.K2 * errors.z2), errors.mu * errors.zeta)
    assert dV3 == pytest.approx(sum(terms), rel=1e-7, abs=1e-7 * sum(map(abs, terms)))

    evaluation = evaluate(law, eta, nu_r, c, ())
    np.testing.assert_allclose(evaluation.z1, errors.z1, atol=1e-12)
    np.testing.assert_allclose(evaluation.z2, errors.z2, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(evaluation.rho, errors.rho, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(evaluation.pi, errors.pi, rtol=1e-12, atol=1e-12)
    assert evaluation.mu == pytest.approx(errors.mu, rel=1e-12, abs=1e-12)
    assert evaluation.zeta == pytest.approx(errors.zeta, abs=1e-15)


@pytest.mark.parametrize("seed", range(4))
def test_printed_equations_fail_eq_19(seed):
    """Reading eq. 18 literally (tilde rates: the estimates move the wrong way) or sigma with
    tildes breaks the identity; a correct law is not an accident of the check."""
    rng = np.random.default_rng(100 + seed)
    vessel = random_vessel(rng)
    law = CpfLaw(PATHS[0], R=1.0, gains=random_gains(rng), model=vessel.nominal())
    nu_c = rng.uniform(-1.5, 1.5, 2)
    eta, nu_r, c = random_state(rng, law, vessel.phi_u)
    x = np.concatenate((eta, nu_r, c))
    M = law.model.M
    errors = Errors(law, eta, nu_r, c)
    g = law.gains
    eq19 = -errors.z1 @ (g.K1 * errors.z1) - errors.z2 @ (g.K2 * errors.z2) + errors.mu * errors.zeta

    def V3(y):
        return V3_of(law, y[:3], y[3:6], y[6:], nu_c, vessel.phi_u)

    def printed_rates_tau(eta_, nu_r_, c_):
        # sigma uses the (printed) estimate rate -Sigma rho instead of +Sigma rho
        e = Errors(law, eta_, nu_r_, c_)
        rate = g.Sigma * e.rho
        return M @ (e.sigma(e.nu_hat, -rate) - e.sigma(e.nu_hat, rate))

    f = closed_loop(law, vessel, nu_c, x, tau_change=printed_rates_tau, rate_sign=-1.0)
    assert abs(directional_derivative(V3, x, f) - eq19) > 1e-3 * abs(eq19)

    def printed_sigma_tau(eta_, nu_r_, c_):
        e = Errors(law, eta_, nu_r_, c_)
        nu_tilde = np.array((nu_c[0], nu_c[1], 0.0)) - e.nu_hat
        rate = g.Sigma * e.rho
        return M @ (e.sigma(nu_tilde, rate) - e.sigma(e.nu_hat, rate))

    f = closed_loop(law, vessel, nu_c, x, tau_change=printed_sigma_tau)
    assert abs(directional_derivative(V3, x, f) - eq19) > 1e-3 * abs(eq19)


def fleet_problem(seed: int, n: int, topology: str):
    rng = np.random.default_rng(seed)
    edges = topology_edges(topology, n)
    adjacent = [sorted({j for e in edges for j in e if i in e} - {i}) for i in range(n)]
    vessels = [random_vessel(rng) for _ in range(n)]
    v_L = rng.uniform(0.2, 0.8)
    laws = []
    for i in range(n):
        gains = random_gains(rng)
        gains = CpfGains(gains.K1, gains.K2, gains.Sigma, gains.Gamma, gains.e, gains.b, gains.d, v_L)
        laws.append(CpfLaw(Circle(20.0 + 10 * i), R=(20.0 + 10 * i) / 20.0, gains=gains,
                           model=vessels[i].nominal()))
    nu_c = rng.uniform(-1.5, 1.5, 2)
    x = np.concatenate([np.concatenate(random_state(rng, law, v.phi_u)) for law, v in zip(laws, vessels)])
    return edges, adjacent, vessels, laws, nu_c, x


def fleet_field(laws, vessels, adjacent, nu_c, x):
    states = x.reshape(len(laws), 14)
    xi = [float(s[6]) / law.R for law, s in zip(laws, states)]
    return np.concatenate([
        closed_loop(law, vessel, nu_c, s, [xi[j] for j in adjacent[i]])
        for i, (law, vessel, s) in enumerate(zip(laws, vessels, states))
    ])


def fleet_Vc(laws, vessels, edges, nu_c, x, with_estimates=True) -> float:
    states = x.reshape(len(laws), 14)
    value = 0.0
    xi = []
    for law, vessel, s in zip(laws, vessels, states):
        g = law.gains
        value += g.d / g.e * V3_of(law, s[:3], s[3:6], s[6:], nu_c, vessel.phi_u, with_estimates)
        value += 0.5 * (s[7] - law.R * g.v_L) ** 2 / g.e
        xi.append(s[6] / law.R)
    return value + 0.5 * sum((xi[i] - xi[j]) ** 2 for i, j in edges)  # theta'theta = xi'L xi


@pytest.mark.parametrize("seed, n, topology",
                         [(0, 3, "line"), (1, 4, "ring"), (2, 5, "star"), (3, 4, "complete")])
def test_Vc_derivative_is_eq_23(seed, n, topology):
    edges, adjacent, vessels, laws, nu_c, x = fleet_problem(seed, n, topology)
    f = fleet_field(laws, vessels, adjacent, nu_c, x)
    dVc = directional_derivative(lambda y: fleet_Vc(laws, vessels, edges, nu_c, y), x, f)
    terms = []
    for law, s in zip(laws, x.reshape(n, 14)):
        errors = Errors(law, s[:3], s[3:6], s[6:])
        g = law.gains
        terms.append(-g.b / g.e * errors.zeta ** 2)
        terms.append(-g.d / g.e * (errors.z1 @ (g.K1 * errors.z1) + errors.z2 @ (g.K2 * errors.z2)))
    assert dVc == pytest.approx(sum(terms), rel=1e-7, abs=1e-7 * sum(map(abs, terms)))

    # the paper's eq. 20 with V_i lacking the estimation terms is not a Lyapunov function here
    dVc_printed = directional_derivative(
        lambda y: fleet_Vc(laws, vessels, edges, nu_c, y, with_estimates=False), x, f)
    assert abs(dVc_printed - sum(terms)) > 1e-3 * abs(sum(terms))


def test_cooperation_term_sums_neighbours_in_the_given_order():
    law = CpfLaw(Circle(40.0), R=4 / 3, gains=random_gains(np.random.default_rng(5)),
                 model=PAPER_VESSEL.nominal())
    eta, nu_r, c = random_state(np.random.default_rng(6), law, PAPER_VESSEL.phi_u)
    neighbours = [10.3, 47.1, 0.2]
    ev = evaluate(law, eta, nu_r, c, neighbours)
    g = law.gains
    xi = c[0] / law.R
    disagreement = (xi - neighbours[0]) + (xi - neighbours[1]) + (xi - neighbours[2])
    assert ev.xi == xi
    assert ev.c_dot[1] == -g.d * ev.mu - g.b * ev.zeta - (g.e / law.R) * disagreement
    assert ev.c_dot[0] == c[1]
    np.testing.assert_array_equal(ev.c_dot[2:4], g.Sigma[:2] * ev.rho[:2])
    np.testing.assert_array_equal(ev.c_dot[4:], g.Gamma * ev.pi)
    again = evaluate(law, eta, nu_r, c, neighbours)
    assert again.tau.tobytes() == ev.tau.tobytes() and again.c_dot.tobytes() == ev.c_dot.tobytes()


def test_heading_error_is_an_angle_difference():
    law = CpfLaw(Circle(30.0), R=1.0, gains=random_gains(np.random.default_rng(7)),
                 model=PAPER_VESSEL.nominal())
    eta, nu_r, c = random_state(np.random.default_rng(8), law, PAPER_VESSEL.phi_u)
    turned = eta + np.array((0.0, 0.0, 6 * math.pi))
    a, b = evaluate(law, eta, nu_r, c, ()), evaluate(law, turned, nu_r, c, ())
    np.testing.assert_allclose(a.z1, b.z1, atol=1e-12)
    np.testing.assert_allclose(a.tau, b.tau, rtol=1e-9, atol=1e-9)
    assert -math.pi < a.z1[2] <= math.pi


def test_a_vessel_on_its_path_with_true_estimates_stays_on_it():
    """Physics: with z1 = 0, z2 = 0 and exact estimates the law holds the vessel on the circle
    at the desired speed against the current (eq. 5 integrated independently)."""
    law = CpfLaw(Circle(30.0), R=1.0, gains=PAPER_GAINS, model=PAPER_VESSEL.nominal())
    nu_c = np.array((1.0, -1.0))
    c0 = np.array((10.0, law.v_d, *nu_c, *PAPER_VESSEL.phi_u))
    eta0 = law.path.evaluate(10.0)[0]
    nu_r0 = evaluate(law, eta0, np.zeros(3), c0, ()).alpha  # z2 = 0: alpha does not depend on nu_r

    def field(_t, x):
        return closed_loop(law, PAPER_VESSEL, nu_c, x)

    solution = solve_ivp(field, (0.0, 60.0), np.concatenate((eta0, nu_r0, c0)), method="DOP853",
                         rtol=1e-11, atol=1e-11)
    eta, c = solution.y[:3, -1], solution.y[6:, -1]
    assert c[0] == pytest.approx(10.0 + 60.0 * 0.4, abs=1e-6)
    np.testing.assert_allclose(eta, law.path.evaluate(c[0])[0], atol=1e-6)
    np.testing.assert_allclose(c[2:], c0[2:], atol=1e-9)


def test_integrate_is_rk4_of_the_held_system():
    rng = np.random.default_rng(9)
    law = CpfLaw(PATHS[2], R=1.2, gains=PAPER_GAINS, model=PAPER_VESSEL.nominal())
    eta, nu_r, c = random_state(rng, law, PAPER_VESSEL.phi_u)
    neighbour_xi = [3.0, 80.0]
    h = 0.05
    held = solve_ivp(lambda _t, y: evaluate(law, eta, nu_r, y, neighbour_xi).c_dot, (0.0, h), c,
                     method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    one_step = integrate(law, eta, nu_r, c, neighbour_xi, h)
    np.testing.assert_allclose(one_step, held, rtol=1e-8, atol=1e-8 * np.abs(c).max())
    two_steps = integrate(law, eta, nu_r, integrate(law, eta, nu_r, c, neighbour_xi, h / 2), neighbour_xi, h / 2)
    coarse, fine = np.abs(one_step - held).max(), np.abs(two_steps - held).max()
    assert fine < coarse / 10  # fourth order: halving the step divides the error by ~16


def test_lyapunov_helpers_match_hand_computation():
    z1, z2 = np.array((1.0, -2.0, 0.5)), np.array((0.1, 0.2, -0.3))
    M = np.diag((2.0, 3.0, 4.0))
    value = lyapunov_V3(z1.tolist(), z2.tolist(), M.tolist(), (0.2, -0.1), (1.0, 2.0, 3.0, 4.0),
                        (0.1, 0.2, 0.0), (1.0, 2.0, 3.0, 4.0))
    expected = 0.5 * (1 + 4 + 0.25) + 0.5 * (2 * 0.01 + 3 * 0.04 + 4 * 0.09) \
        + 0.5 * (0.04 / 0.1 + 0.01 / 0.2) + 0.5 * (1 + 2 + 3 + 4)
    assert value == pytest.approx(expected, rel=1e-14)
    Vc = composite_Vc([1.0, 2.0], np.array([0.5]), np.array([0.1, -0.2]), [0.01, 0.02], [0.1, 0.4])
    assert Vc == pytest.approx(0.1 * 1 + 0.05 * 2 + 0.5 * 0.25 + 0.5 * (0.01 / 0.1 + 0.04 / 0.4))
    G = np.array([[1.0], [-1.0]]) / math.sqrt(0.5) / 2
    np.testing.assert_allclose(cooperation_error(np.array([3.0, 1.0]), G), [2.0 / math.sqrt(2)])


def test_initial_estimates_are_off_by_exactly_the_relative_error():
    current, phi_u = np.array((1.0, -1.0)), PAPER_VESSEL.phi_u
    draws = [initial_estimates(current, phi_u, 0.3, estimate_signs(7, i)) for i in range(20)]
    for nu_c_hat, phi_hat in draws:
        np.testing.assert_allclose(np.abs(nu_c_hat / current - 1), 0.3, rtol=1e-12)
        np.testing.assert_allclose(np.abs(phi_hat / phi_u - 1), 0.3, rtol=1e-12)
    signs = np.array([np.sign(np.concatenate(d) / np.concatenate((current, phi_u)) - 1) for d in draws])
    assert (signs > 0).any(axis=0).all() and (signs < 0).any(axis=0).all()  # both signs drawn
    assert estimate_signs(7, 3) == estimate_signs(7, 3) != estimate_signs(8, 3)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"K1": (0.1, 0.1)}, "CPF gain K1 must be 3 positive numbers (its diagonal), got [0.1, 0.1]"),
        ({"K2": (1.0, -1.0, 1.0)},
         "CPF gain K2 must be 3 positive numbers (its diagonal), got [1.0, -1.0, 1.0]"),
        ({"Sigma": (1e-3, 1e-3, 1e-3)},
         "CPF gain Sigma must be its diagonal (s1, s2, 0) with s1, s2 > 0, got [0.001, 0.001, 0.001]"),
        ({"Gamma": (1.0, 1.0, 1.0)},
         "CPF gain Gamma must be 4 positive numbers (its diagonal), got [1.0, 1.0, 1.0]"),
        ({"e": 0.0}, "CPF gain e must be a positive number, got 0.0"),
        ({"v_L": -0.4}, "CPF gain v_L must be a positive number, got -0.4"),
    ],
)
def test_bad_gains_are_config_errors(change, message):
    gains = {"K1": (0.0375,) * 3, "K2": (200.0,) * 3, "Sigma": (1e-3, 1e-3, 0.0),
                 "Gamma": (50.0, 100.0, 100.0, 100.0), "e": 0.1, "b": 1.0, "d": 0.01, "v_L": 0.4}
    with pytest.raises(ControllerSettingsError) as error:
        CpfGains(**{**gains, **change})
    assert str(error.value) == message


@pytest.mark.parametrize("path_index", range(len(PATHS)))
def test_integrate_equals_plain_rk4_of_all_eight_states_bit_for_bit(path_index):
    """`CpfLaw.integrate` carries only (gamma, gamma_dot, nu_c_hat) through its stages, since
    c_dot does not depend on phi_hat; the result must still be classical RK4 of the whole c."""
    rng = np.random.default_rng(20 + path_index)
    law = CpfLaw(PATHS[path_index], R=1.1, gains=random_gains(rng), model=PAPER_VESSEL.nominal())
    eta, nu_r, c = random_state(rng, law, PAPER_VESSEL.phi_u)
    xi = float(c[0]) / law.R
    neighbour_xi = [xi + 0.7, xi - 2.0]
    h = 0.1

    def f(y):
        return evaluate(law, eta, nu_r, y, neighbour_xi).c_dot

    k1 = f(c)
    k2 = f(c + 0.5 * h * k1)
    k3 = f(c + 0.5 * h * k2)
    k4 = f(c + h * k3)
    y = c + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    held = law.hold(*eta.tolist(), *nu_r.tolist())
    fast = law.integrate(held, c.tolist(), law.terms_held(held, c.tolist(), neighbour_xi).c_dot, neighbour_xi, h)
    assert all(type(value) is float for value in fast)
    assert np.array(fast).tobytes() == y.tobytes()


@pytest.mark.parametrize("n, topology", [(1, "line"), (3, "line"), (5, "ring"), (8, "star"), (6, "complete")])
def test_fleet_measures_from_packed_records_match_the_edge_sums(n, topology):
    """theta'theta = xi' L xi = sum over edges (xi_i - xi_j)^2 (L = G G^T), so V_c of eq. 20 is
    computed here from the edges alone, and theta checked by its definition G^T xi."""
    rng = np.random.default_rng(n)
    edges = topology_edges(topology, n)
    d, e = rng.uniform(0.005, 0.05, n).tolist(), rng.uniform(0.05, 0.5, n).tolist()
    fleet = CpfFleet(n, edges, d, e)
    stride = 7  # each vessel's record: padding around its xi, zeta and V3
    where = [{"xi": slice(i * stride + 1, i * stride + 2), "zeta": slice(i * stride + 3, i * stride + 4),
              "V3": slice(i * stride + 6, i * stride + 7)} for i in range(n)]
    evaluate = fleet.packed(where)
    for _ in range(5):
        values = rng.normal(size=n * stride)
        xi, zeta, V3 = (values[[w[name].start for w in where]] for name in ("xi", "zeta", "V3"))
        *theta, V_c = evaluate(memoryview(values))
        assert len(theta) == n - 1 == fleet.fields["theta"]
        np.testing.assert_allclose(theta, fleet.G.T @ xi, rtol=1e-12, atol=1e-14)
        expected = (sum(d_i / e_i * v for d_i, e_i, v in zip(d, e, V3))
                    + 0.5 * sum((xi[i] - xi[j]) ** 2 for i, j in edges)
                    + 0.5 * sum(z * z / e_i for z, e_i in zip(zeta, e)))
        assert V_c == pytest.approx(expected, rel=1e-12, abs=1e-15)
    # without the evaluation truth V3 is NaN: V_c is unknown, theta is not
    values[[w["V3"].start for w in where]] = math.nan
    *theta, V_c = evaluate(memoryview(values))
    np.testing.assert_allclose(theta, fleet.G.T @ values[[w["xi"].start for w in where]], rtol=1e-12, atol=1e-14)
    assert math.isnan(V_c)


def test_fleet_measures_refuse_records_they_cannot_read():
    fleet = CpfFleet(3, topology_edges("line", 3), [0.01] * 3, [0.1] * 3)
    where = [{"xi": slice(3 * i, 3 * i + 1), "zeta": slice(3 * i + 1, 3 * i + 2), "V3": slice(3 * i + 2, 3 * i + 3)}
             for i in range(3)]
    with pytest.raises(ValueError, match=r"^the fleet has 3 vessels, the records 2$"):
        fleet.packed(where[:2])
    evaluate = fleet.packed(where)
    with pytest.raises(ValueError, match=r"a tick's values must be at least 9 float64, got 64 bytes of format d"):
        evaluate(memoryview(np.zeros(8)))
    with pytest.raises(ValueError, match=r"at least 9 float64, got 36 bytes of format f"):
        evaluate(memoryview(np.zeros(9, dtype=np.float32)))
