"""Reference solutions of a fleet's closed loop, in plain numpy and scipy.

`simulate_reference` is monolithic: every vessel's plant (eq. 5) and controller state in one
ODE, control in continuous time, integrated by scipy at tight tolerances. It shares nothing
with the co-simulation (no FMU, no network, no sampling or hold), so a co-simulated run
converging to it as the step shrinks checks the whole chain. The coupling between vessels is
computed there in the fleet-wide form of eq. 22, u += -E R^-1 G theta with theta = G^T xi,
rather than by the per-vessel neighbour sum of eq. 24 inside CpfLaw.

`simulate_sampled` is the lockstep discretisation itself (controller by `CpfLaw.integrate`,
force held over the tick, plant by RK4), so a co-simulated run with RK4 plant steps should
match it to rounding, and it converges to the monolithic reference at first order in h.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from agents.cpf.law import (
    CpfGains,
    CpfLaw,
    composite_Vc,
    cooperation_error,
    estimate_signs,
    initial_estimates,
    lyapunov_V3,
)
from agents.cpf.model import PAPER_VESSEL, VesselParameters, plant_rhs
from agents.graph import (
    Edge,
    laplacian,
    laplacian_factor,
    neighbours,
    require_connected,
    validate_edges,
)
from agents.paths import Circle

PLANT_STATES = 6       # eta (3), nu_r (3)
CONTROLLER_STATES = 8  # c
VESSEL_STATES = PLANT_STATES + CONTROLLER_STATES


@dataclass(frozen=True, eq=False)
class FleetSetup:
    """A fleet's closed-loop problem: laws (path, R, gains, nominal model), graph, true plants,
    true current (u_c, v_c) and initial states, vessels indexed 0..n-1."""

    laws: tuple[CpfLaw, ...]
    edges: tuple[Edge, ...]
    vessels: tuple[VesselParameters, ...]
    current: np.ndarray  # (2,)
    eta0: np.ndarray     # (n, 3)
    nu_r0: np.ndarray    # (n, 3)
    c0: np.ndarray       # (n, 8)

    @property
    def n(self) -> int:
        return len(self.laws)


@dataclass(frozen=True, eq=False)
class ReferenceSolution:
    """Time series on the sample grid t (T,); vessel axes are (T, n, ...)."""

    t: np.ndarray
    eta: np.ndarray     # (T, n, 3)
    nu_r: np.ndarray    # (T, n, 3)
    c: np.ndarray       # (T, n, 8)
    tau: np.ndarray     # (T, n, 3)
    z1: np.ndarray      # (T, n, 3)
    xi: np.ndarray      # (T, n)
    zeta: np.ndarray    # (T, n)
    theta: np.ndarray   # (T, n - 1)
    V3: np.ndarray      # (T, n)
    V_c: np.ndarray     # (T,)


def paper_gains() -> CpfGains:
    """Section 7's gains (identical for every vessel)."""
    return CpfGains(
        K1=(0.0375,) * 3, K2=(200.0,) * 3, Sigma=(1e-3, 1e-3, 0.0),
        Gamma=(50.0, 100.0, 100.0, 100.0), e=0.1, b=1.0, d=0.01, v_L=0.4,
    )


def paper_example(seed: int = 0, relative_error: float = 0.3) -> FleetSetup:
    """Section 7 as read in docs/cpf-law.md ("The paper's example"): three identical vessels on ccw circles of radius 30, 40,
    50 m about the origin, R = (1, 4/3, 5/3), line graph 0-1-2, current (1, -1) m/s, vessel i
    (1-based) starting at (50 + 10 i, 10 (i - 1), pi/2) at rest relative to the water, with
    gamma = 0, gamma_dot = R v_L and estimates `relative_error` off (signs drawn from `seed`,
    vessel by vessel)."""
    current = np.array((1.0, -1.0))
    gains = paper_gains()
    laws, c0, eta0 = [], [], []
    for i in range(1, 4):
        radius = 10.0 * (i + 2)
        law = CpfLaw(Circle(radius), R=radius / 30.0, gains=gains, model=PAPER_VESSEL.nominal())
        signs = estimate_signs(seed, i - 1)
        nu_c_hat0, phi_hat0 = initial_estimates(current, PAPER_VESSEL.phi_u, relative_error, signs)
        laws.append(law)
        c0.append((0.0, law.v_d, *nu_c_hat0, *phi_hat0))
        eta0.append((50.0 + 10.0 * i, 10.0 * (i - 1), math.pi / 2))
    return FleetSetup(
        laws=tuple(laws),
        edges=((0, 1), (1, 2)),
        vessels=(PAPER_VESSEL,) * 3,
        current=current,
        eta0=np.array(eta0),
        nu_r0=np.zeros((3, 3)),
        c0=np.array(c0),
    )


def _pack(setup: FleetSetup) -> np.ndarray:
    return np.concatenate([setup.eta0, setup.nu_r0, setup.c0], axis=1).reshape(-1)


def _graph_factor(setup: FleetSetup) -> np.ndarray:
    edges = validate_edges(setup.n, setup.edges)
    require_connected(setup.n, edges)
    return laplacian_factor(laplacian(setup.n, edges))


def simulate_reference(
    setup: FleetSetup,
    t_end: float,
    sample_period: float = 0.5,
    rtol: float = 1e-10,
    atol: float = 1e-10,
) -> ReferenceSolution:
    """Integrate the closed loop over [0, t_end] (DOP853) and sample it every `sample_period`."""
    n = setup.n
    G = _graph_factor(setup)
    R = np.array([law.R for law in setup.laws])
    e = np.array([law.gains.e for law in setup.laws])

    def vector_field(_t: float, x: np.ndarray) -> np.ndarray:
        states = x.reshape(n, VESSEL_STATES)
        xi = states[:, PLANT_STATES] / R
        coupling = -e / R * (G @ cooperation_error(xi, G))  # eq. 22: -E R^-1 G theta
        rates = np.empty_like(states)
        for i, (law, vessel) in enumerate(zip(setup.laws, setup.vessels)):
            eta, nu_r, c = states[i, :3], states[i, 3:6], states[i, 6:]
            terms = law.terms([*eta.tolist(), *nu_r.tolist()], c.tolist(), ())
            rates[i, :3], rates[i, 3:6] = plant_rhs(
                eta, nu_r, np.array(terms.tau), setup.current, vessel
            )
            rates[i, 6:] = terms.c_dot
            rates[i, 7] += coupling[i]
        return rates.reshape(-1)

    samples = round(t_end / sample_period)
    t_eval = np.linspace(0.0, samples * sample_period, samples + 1)
    solution = solve_ivp(
        vector_field, (0.0, t_eval[-1]), _pack(setup), method="DOP853",
        t_eval=t_eval, rtol=rtol, atol=atol,
    )
    if not solution.success:
        raise RuntimeError(f"reference integration failed: {solution.message}")
    return _observe(setup, G, solution.t, solution.y.T.reshape(-1, n, VESSEL_STATES))


def simulate_sampled(
    setup: FleetSetup, t_end: float, h: float, sample_period: float = 0.5
) -> ReferenceSolution:
    """The lockstep scheme at step h: each tick every vessel reads its plant and its sorted
    neighbours' xi_j(t), advances c by `CpfLaw.integrate`, and its plant is advanced by
    one RK4 step of eq. 5 with tau held. Sampled every `sample_period` (a multiple of h)."""
    G = _graph_factor(setup)
    adjacent = neighbours(setup.n, setup.edges)
    ticks, every = round(t_end / h), round(sample_period / h)
    if ticks % every:
        raise ValueError("t_end must be a whole number of sample periods")
    plant = np.concatenate([setup.eta0, setup.nu_r0], axis=1)
    c = setup.c0.astype(float)
    samples = [np.concatenate([plant, c], axis=1)]
    for tick in range(1, ticks + 1):
        xi = [float(c_i[0]) / law.R for law, c_i in zip(setup.laws, c)]
        for i, (law, vessel) in enumerate(zip(setup.laws, setup.vessels)):
            held = law.hold(*plant[i].tolist())
            neighbour_xi = [xi[j] for j in adjacent[i]]
            terms = law.terms_held(held, c[i].tolist(), neighbour_xi)
            c[i] = law.integrate(held, c[i].tolist(), terms.c_dot, neighbour_xi, h)
            plant[i] = _rk4_plant(plant[i], np.array(terms.tau), setup.current, vessel, h)
        if tick % every == 0:
            samples.append(np.concatenate([plant, c], axis=1))
    t = np.arange(len(samples)) * (every * h)
    return _observe(setup, G, t, np.array(samples))


def _rk4_plant(
    x: np.ndarray, tau: np.ndarray, current: np.ndarray, vessel: VesselParameters, h: float
) -> np.ndarray:
    def f(y: np.ndarray) -> np.ndarray:
        return np.concatenate(plant_rhs(y[:3], y[3:], tau, current, vessel))

    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _observe(setup: FleetSetup, G: np.ndarray, t: np.ndarray, x: np.ndarray) -> ReferenceSolution:
    """Errors, coordination variables and Lyapunov functions along the sampled solution."""
    steps, n = x.shape[0], setup.n
    eta, nu_r, c = x[:, :, :3], x[:, :, 3:6], x[:, :, 6:]
    tau = np.empty((steps, n, 3))
    z1 = np.empty((steps, n, 3))
    V3 = np.empty((steps, n))
    for k in range(steps):
        for i, (law, vessel) in enumerate(zip(setup.laws, setup.vessels)):
            terms = law.terms([*eta[k, i].tolist(), *nu_r[k, i].tolist()], c[k, i].tolist(), ())
            tau[k, i], z1[k, i] = terms.tau, terms.z1
            V3[k, i] = lyapunov_V3(
                terms.z1, terms.z2, vessel.M.tolist(),
                (setup.current - c[k, i, 2:4]).tolist(), (vessel.phi_u - c[k, i, 4:8]).tolist(),
                law.gains.Sigma.tolist(), law.gains.Gamma.tolist(),
            )
    R = np.array([law.R for law in setup.laws])
    xi = c[:, :, 0] / R
    zeta = c[:, :, 1] - R * np.array([law.gains.v_L for law in setup.laws])
    theta = xi @ G
    d = [law.gains.d for law in setup.laws]
    e = [law.gains.e for law in setup.laws]
    V_c = np.array([composite_Vc(V3[k], theta[k], zeta[k], d, e) for k in range(steps)])
    return ReferenceSolution(t, eta, nu_r, c, tau, z1, xi, zeta, theta, V3, V_c)
