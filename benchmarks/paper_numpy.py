"""The paper's closed loop as a plain sampled-data numpy script: the baseline `paper_run.py`
times `cosim run configs/paper.yaml` against.

Written as a control engineer would without a co-simulation framework: section 7's three
vessels, numpy vectors and matrices per vessel and step, the CPF law in its matrix form
(J, S, M, C, Phi), its controller state advanced by RK4 over the step with the plant sample and
the neighbours' xi held, the vessel dynamics of eq. 5 by RK4 at h = 0.1 s with tau held; the
trajectories and errors kept in arrays, the final errors printed, the paper's two figures drawn
with pyplot. It imports nothing of this project, so it shares no code with what it is compared to.

    python benchmarks/paper_numpy.py [--out DIR]

The last line printed is JSON: the phase times (s) and where the trajectories were saved.
"""

from __future__ import annotations

import time

STARTED = time.perf_counter()

import argparse  # noqa: E402
import hashlib  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

# Section 7: plant, nominal model, gains, fleet.
H, DURATION, SEED = 0.1, 600.0, 2007
NU_C = np.array([1.0, -1.0, 0.0])
M = np.diag([421.8, 1008.1, 690.5])
M_INV = np.linalg.inv(M)
PHI_K = np.array([-0.5, -0.26])  # X_u, N_r
PHI_U = np.array([-23.1, -926.0, 227.6, -1764.2])  # X_|u|u, Y_uv, Y_ur, N_|r|r
K1, K2 = np.diag([0.0375] * 3), np.diag([200.0] * 3)
SIGMA, GAMMA = np.diag([1e-3, 1e-3, 0.0]), np.diag([50.0, 100.0, 100.0, 100.0])
E, B, D, V_L = 0.1, 1.0, 0.01, 0.4
RADII = np.array([30.0, 40.0, 50.0])
R = RADII / 30.0
NEIGHBOURS = [[1], [0, 2], [1]]
G_T = np.array([[1.0, -1.0, 0.0], [0.0, 1.0, -1.0]])  # theta = G^T xi for the line graph


def J(psi: float) -> np.ndarray:
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def S(w: np.ndarray) -> np.ndarray:
    return np.array([-w[1], w[0], 0.0])


def C(nu: np.ndarray) -> np.ndarray:
    r = nu[2]
    return np.array([[0.0, -M[1, 1] * r, 0.0], [M[0, 0] * r, 0.0, 0.0], [0.0, 0.0, 0.0]])


def Phi_k(nu: np.ndarray) -> np.ndarray:
    return np.array([[nu[0], 0.0], [0.0, 0.0], [0.0, nu[2]]])


def Phi_u(nu: np.ndarray) -> np.ndarray:
    u, v, r = nu
    return np.array([[abs(u) * u, 0.0, 0.0, 0.0], [0.0, u * v, u * r, 0.0], [0.0, 0.0, 0.0, abs(r) * r]])


def path(i: int, gamma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """eta_d, eta_d', eta_d'' of vessel i's ccw circle about the origin, gamma the arc length."""
    rho = RADII[i]
    a = gamma / rho
    c, s = math.cos(a), math.sin(a)
    return (np.array([rho * c, rho * s, a + math.pi / 2]), np.array([-s, c, 1.0 / rho]),
            np.array([-c / rho, -s / rho, 0.0]))


def wrap(angle: float) -> float:
    return math.pi - (math.pi - angle) % (2 * math.pi)


def law(i: int, eta: np.ndarray, nu: np.ndarray, c: np.ndarray, xi_j: list[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tau, c_dot, z1) of vessel i: sections 5 and 6 of the paper, c = (gamma, gamma_dot,
    nu_c_hat (2), phi_hat (4))."""
    gamma, gamma_dot, nu_c_hat, phi_hat = c[0], c[1], np.array([c[2], c[3], 0.0]), c[4:]
    v_d = R[i] * V_L
    eta_d, d1, d2 = path(i, gamma)
    Jt = J(eta[2]).T
    z1 = Jt @ (eta - eta_d)
    z1[2] = wrap(eta[2] - eta_d[2])
    drift = Jt @ (nu_c_hat - d1 * v_d)
    alpha = -drift - K1 @ z1
    z2 = nu - alpha
    rho = Jt.T @ (z1 + K1 @ M @ z2)
    nu_c_hat_dot = SIGMA @ rho
    phi_hat_dot = GAMMA @ Phi_u(nu).T @ z2
    alpha_gamma = K1 @ Jt @ d1 + Jt @ d2 * v_d
    mu = -d1 @ Jt.T @ z1 - alpha_gamma @ M @ z2
    xi = gamma / R[i]
    u = -D * mu - B * (gamma_dot - v_d) - E / R[i] * sum(xi - x for x in xi_j)
    sigma = -K1 @ (nu - nu[2] * S(z1) + Jt @ nu_c_hat) + nu[2] * S(drift) - Jt @ nu_c_hat_dot
    tau = -z1 - K2 @ z2 + C(nu) @ nu - Phi_k(nu) @ PHI_K - Phi_u(nu) @ phi_hat + M @ (sigma + alpha_gamma * v_d)
    return tau, np.concatenate([[gamma_dot, u], nu_c_hat_dot[:2], phi_hat_dot]), z1


def plant(x: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Eq. 5: eta_dot = J nu_r + nu_c, M nu_r_dot = tau - C nu_r + Phi_k phi_k + Phi_u phi_u."""
    eta, nu = x[:3], x[3:]
    return np.concatenate([J(eta[2]) @ nu + NU_C, M_INV @ (tau - C(nu) @ nu + Phi_k(nu) @ PHI_K + Phi_u(nu) @ PHI_U)])


def rk4(f, x: np.ndarray, h: float, k1: np.ndarray | None = None) -> np.ndarray:
    """One classical RK4 step of x' = f(x); `k1`: f(x) when already known."""
    k1 = f(x) if k1 is None else k1
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def initial_estimates(i: int) -> np.ndarray:
    """30 % off the truth, the sign per component drawn as the project draws it (so the runs compare)."""
    digest = hashlib.sha256(f"cosim/initial-estimates/{SEED}/{i}".encode()).digest()
    signs = np.array([1.0 if digest[k] & 1 else -1.0 for k in range(6)])
    return np.concatenate([NU_C[:2], PHI_U]) * (1.0 + 0.3 * signs)


def simulate() -> dict[str, np.ndarray]:
    steps = round(DURATION / H)
    x = np.array([[50.0 + 10.0 * i, 10.0 * (i - 1), math.pi / 2, 0.0, 0.0, 0.0] for i in range(1, 4)])
    c = np.array([np.concatenate([[0.0, R[i] * V_L], initial_estimates(i)]) for i in range(3)])
    out = {name: np.empty((steps + 1, 3, size)) for name, size in (("x", 6), ("c", 8), ("tau", 3), ("z1", 3))}
    for k in range(steps + 1):
        xi = c[:, 0] / R
        for i in range(3):
            xi_j = [xi[j] for j in NEIGHBOURS[i]]
            tau, c_dot, z1 = law(i, x[i, :3], x[i, 3:], c[i], xi_j)
            out["x"][k, i], out["c"][k, i], out["tau"][k, i], out["z1"][k, i] = x[i], c[i], tau, z1
            if k == steps:
                continue

            # The controller state over the step with the plant sample and the xi_j held.
            c_next = rk4(lambda ci, i=i, xi_j=xi_j: law(i, x[i, :3], x[i, 3:], ci, xi_j)[1], c[i], H, c_dot)
            x[i] = rk4(lambda y, tau=tau: plant(y, tau), x[i], H)
            c[i] = c_next
    return out


def figures(t: np.ndarray, run: dict[str, np.ndarray], theta: np.ndarray, zeta: np.ndarray, z1: np.ndarray, out: Path) -> None:
    fig, ax = plt.subplots(figsize=(6.4, 6.0), layout="constrained")
    a = np.linspace(0, 2 * math.pi, 400)
    for i in range(3):
        ax.plot(RADII[i] * np.cos(a), RADII[i] * np.sin(a), "--", color=f"C{i}", linewidth=1.0)
        ax.plot(run["x"][:, i, 0], run["x"][:, i, 1], color=f"C{i}", linewidth=1.6, label=f"vessel v{i + 1}")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend()
    fig.savefig(out / "numpy-trajectories.png", dpi=150)
    plt.close(fig)
    fig, axes = plt.subplots(3, 1, figsize=(6.4, 7.2), sharex=True, layout="constrained")
    for k in range(theta.shape[1]):
        axes[0].plot(t, theta[:, k], label=rf"$\theta_{k + 1}$")
    for i in range(3):
        axes[1].plot(t, zeta[:, i], label=rf"$\zeta$ of v{i + 1}")
        axes[2].plot(t, z1[:, i], label=rf"$\|z_1\|$ of v{i + 1}")
    for axis, label in zip(axes, (r"$\theta$ [m]", r"$\zeta_i$ [m/s]", r"$\|z_{1i}\|$")):
        axis.set_ylabel(label)
        axis.legend(loc="upper right")
    axes[2].set_xlabel("time t [s]")
    fig.savefig(out / "numpy-errors.png", dpi=150)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="folder for the figures and trajectories")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp())
    out.mkdir(parents=True, exist_ok=True)
    started_loop = time.perf_counter()
    run = simulate()
    looped = time.perf_counter()
    t = np.arange(run["x"].shape[0]) * H
    xi = run["c"][:, :, 0] / R
    theta = xi @ G_T.T
    zeta = run["c"][:, :, 1] - R * V_L
    z1 = np.linalg.norm(run["z1"], axis=2)
    within = (z1 < 0.5).all(axis=1) & (np.abs(zeta) < 0.01).all(axis=1) & (np.linalg.norm(theta, axis=1) < 0.05)
    outside = np.flatnonzero(~within)
    converged = t[outside[-1] + 1] if within[-1] and outside.size else math.nan
    print(f"|z1| final {' / '.join(f'{value:.3f}' for value in z1[-1])} m, |theta| final "
          f"{np.linalg.norm(theta[-1]):.4f}, converged from t = {converged:.1f} s")
    measured = time.perf_counter()
    figures(t, run, theta, zeta, z1, out)
    drawn = time.perf_counter()
    np.save(out / "numpy-trajectories.npy", run["x"][:, :, :3])
    print(json.dumps({
        "startup": started_loop - STARTED, "loop": looped - started_loop, "metrics": measured - looped,
        "figures": drawn - measured, "trajectories": str(out / "numpy-trajectories.npy"),
    }))


if __name__ == "__main__":
    main()
