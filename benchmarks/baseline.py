"""The hand-written baseline of the benchmarks: what a user would write instead of cdoc.

A plain CasADi `nlpsol` hp-LGR transcription of the paper's augmented Zermelo and LQR
problems, written from the equations. It imports casadi and numpy only, never cdoc, so
a whole-process baseline that uses it pays none of cdoc's costs.
"""

from __future__ import annotations

import casadi as cs
import numpy as np


def zermelo_augmented():
    """Zermelo's C-DOC dynamics from the paper's equations (section 4.1)."""
    z = cs.SX.sym("z", 5)  # x1, x2, lambda1, lambda2, mu
    u, p, t = cs.SX.sym("u"), cs.SX.sym("p"), cs.SX.sym("t")
    x1, x2, l1, l2, mu = (z[i] for i in range(5))
    del x1, l2
    zdot = cs.vertcat(cs.cos(u) + p * x2, cs.sin(u), 0, -l1 * p, -l1 * x2)
    return cs.Function("f", [z, u, p, t], [zdot, 0, mu**2])


def lqr_a_augmented():
    """The LQR with uncertain a (section 4.2): x' = a x + b u, L = (R1 x^2 + R2 u^2)/2."""
    z = cs.SX.sym("z", 3)  # x, lambda, mu
    u, a, t = cs.SX.sym("u"), cs.SX.sym("a"), cs.SX.sym("t")
    x, lam, mu = z[0], z[1], z[2]
    b, R1, R2 = 1.0, 2.0, 2.0
    zdot = cs.vertcat(a * x + b * u, -(R1 * x + lam * a), -lam * x)
    return cs.Function("f", [z, u, a, t], [zdot, 0.5 * (R1 * x**2 + R2 * u**2), 0.5 * mu**2])


def quadrotor_augmented():
    """The planar quadrotor of benchmarks/quadrotor.yaml with its co-states, as a CasADi
    user writes it: H = L + lambda^T f, lambda' = -H_x, mu' = -H_p by CasADi's AD."""
    x = cs.SX.sym("x", 6)  # x, y, theta, vx, vy, omega
    lam, mu = cs.SX.sym("lam", 6), cs.SX.sym("mu", 3)
    u, p, t = cs.SX.sym("u", 2), cs.SX.sym("p", 3), cs.SX.sym("t")
    m, inertia, c = p[0], p[1], p[2]
    thrust = u[0] + u[1]
    f = cs.vertcat(x[3], x[4], x[5], -thrust * cs.sin(x[2]) / m - c * x[3],
                   thrust * cs.cos(x[2]) / m - 9.81 - c * x[4], (u[0] - u[1]) * 0.25 / inertia)
    L = 0.05 * (u[0] ** 2 + u[1] ** 2) + 5 * ((x[0] - 1) ** 2 + (x[1] - 1) ** 2)
    H = L + cs.dot(lam, f)
    z = cs.vertcat(x, lam, mu)
    zdot = cs.vertcat(f, -cs.gradient(H, x), -cs.gradient(H, p))
    return cs.Function("f", [z, u, p, t], [zdot, L, cs.sumsqr(mu)])


def quadrotor_terminal():
    """phi and lambda(tf) = phi_x, mu(tf) = 0 of the quadrotor."""
    z = cs.SX.sym("z", 15)
    x = z[:6]
    phi = 20 * ((x[0] - 1) ** 2 + (x[1] - 1) ** 2 + x[3] ** 2 + x[4] ** 2 + x[2] ** 2)
    return (lambda zf: cs.Function("phi", [z], [phi])(zf),
            lambda zf: cs.Function("r", [z], [cs.vertcat(z[6:12] - cs.gradient(phi, x),
                                                         z[12:])])(zf))


def baseline_nlp(f, nz, tf, segments, degree, z0_fixed, zf_fixed, lam_final, u_bounds,
                 u_guess, terminal_cost, m=1, l=1):
    """A plain hp-LGR transcription: Lagrange basis on [0, r_1..r_d], Radau quadrature;
    m controls (each with `u_bounds` and `u_guess`), l parameters."""
    # Flipped Radau points: the negated roots of P_{d-1} + P_d, mapped to [0, 1].
    roots = np.polynomial.legendre.legroots([0] * (degree - 1) + [1, 1])
    tau = np.append(0, np.sort((1 - np.real(roots)) / 2))
    C = np.zeros((degree + 1, degree + 1))  # C[j, r]: derivative of basis j at tau_r
    B = np.zeros(degree + 1)  # quadrature weights
    for j in range(degree + 1):
        basis = np.poly1d([1])
        for r in range(degree + 1):
            if r != j:
                basis *= np.poly1d([1, -tau[r]]) / (tau[j] - tau[r])
        C[j] = np.polyder(basis)(tau)
        B[j] = np.polyint(basis)(1.0)
    h = tf / segments
    N = segments * degree
    Z = cs.SX.sym("Z", nz, N + 1)
    U = cs.SX.sym("U", m, N)
    alpha, p = cs.SX.sym("alpha"), cs.SX.sym("p", l)
    times = np.concatenate([k * h + h * tau[1:] for k in range(segments)])
    zdot, L, pen = f.map(N)(Z[:, 1:], U, cs.repmat(p, 1, N), cs.DM(times).T)
    defects, cost, sens = [], 0, 0
    for k in range(segments):
        Zk = Z[:, k * degree:k * degree + degree + 1]
        defects.append(cs.mtimes(Zk, cs.DM(C[:, 1:])) - h * zdot[:, k * degree:(k + 1) * degree])
        cost += h * cs.mtimes(L[k * degree:(k + 1) * degree], cs.DM(B[1:]))
        sens += h * cs.mtimes(pen[k * degree:(k + 1) * degree], cs.DM(B[1:]))
    g = [cs.vec(cs.horzcat(*defects)), lam_final(Z[:, -1])]
    objective = terminal_cost(Z[:, -1]) + cost + alpha * sens
    w = cs.veccat(Z, U)
    solver = cs.nlpsol("baseline", "ipopt", {"x": w, "p": cs.vertcat(alpha, p), "f": objective,
                                             "g": cs.vertcat(*g)},
                       {"ipopt.tol": 1e-8, "ipopt.print_level": 0, "print_time": False,
                        "ipopt.sb": "yes", "ipopt.max_iter": 3000})
    lbz = -np.inf * np.ones((nz, N + 1))
    ubz = np.inf * np.ones((nz, N + 1))
    for i, value in z0_fixed.items():
        lbz[i, 0] = ubz[i, 0] = value
    for i, value in zf_fixed.items():
        lbz[i, -1] = ubz[i, -1] = value
    lbw = np.concatenate([lbz.ravel(order="F"), np.full(m * N, u_bounds[0])])
    ubw = np.concatenate([ubz.ravel(order="F"), np.full(m * N, u_bounds[1])])
    z_guess = np.zeros((nz, N + 1))
    for i, value in z0_fixed.items():  # as cdoc: a state with only x(t0) is guessed at it
        if i not in zf_fixed:
            z_guess[i] = value
    u0 = np.repeat(u_guess(times / tf), m)  # column-major: every control at each point
    x0 = np.concatenate([z_guess.ravel(order="F"), u0])
    ng = int(cs.vertcat(*g).numel())

    def solve(alpha_value, p_value, start=None):
        return solver(x0=x0 if start is None else start,
                      p=np.concatenate([[alpha_value], np.atleast_1d(p_value)]), lbx=lbw,
                      ubx=ubw, lbg=np.zeros(ng), ubg=np.zeros(ng))

    return solver, solve


def baseline(name: str, segments: int, degree: int):
    if name == "quadrotor":
        phi, lam_final = quadrotor_terminal()
        return baseline_nlp(
            quadrotor_augmented(), 15, 3.0, segments, degree, {i: 0.0 for i in range(6)}, {},
            lam_final, (0.0, 20.0), lambda s: 4.905 + 0.0 * s, phi, m=2, l=3)
    if name == "zermelo":
        return baseline_nlp(
            zermelo_augmented(), 5, 1.0, segments, degree, {0: 0.0, 1: 0.0}, {1: 0.0},
            lambda z: cs.vertcat(z[2] + 1.0, z[3], z[4]), (-np.pi, np.pi),
            lambda s: 1.0 - 2.0 * s, lambda z: -z[0])
    return baseline_nlp(
        lqr_a_augmented(), 3, 20.0, segments, degree, {0: 1.0}, {},
        lambda z: cs.vertcat(z[1], z[2]), (-np.inf, np.inf), lambda s: 0.0 * s,
        lambda z: 0.0)




def replay_model(name: str):
    """The original (not augmented) model of a Monte-Carlo replay, from the equations:
    (rates f(x, u, p) with the running cost L appended, phi(x, p), x0)."""
    if name == "zermelo":  # x1' = cos u + p x2, x2' = sin u; J = -x1(tf)
        return (lambda x, u, p: np.array([np.cos(u[0]) + p[0] * x[1], np.sin(u[0]), 0.0]),
                lambda x, p: -x[0], np.array([0.0, 0.0]))
    if name == "lqr_a_stable":  # x' = a x + u; J = integral of (2 x^2 + 2 u^2) / 2
        return (lambda x, u, p: np.array([p[0] * x[0] + u[0], x[0] ** 2 + u[0] ** 2]),
                lambda x, p: 0.0, np.array([1.0]))
    raise ValueError(f"no replay model for {name}")


def shuttle_model():
    """Betts' shuttle entry (problems/published/shuttle_reentry.yaml) written out by hand:
    (rates f(x, u, p) with no running cost, the stop h - 80000, x0); J = -theta."""
    Re, mu, S, rho0 = 20902900.0, 1.4076539e16, 2690.0, 0.002378
    m, deg = 203000.0 / 32.174, np.pi / 180

    def rates(x, u, p):
        h, _, theta, v, gamma, psi = x
        aoa, bank = u
        r, rho = Re + h, rho0 * np.exp(-h / p[0])
        q = 0.5 * S * rho * v**2
        lift, drag = q * (-0.20704 + 0.029244 * aoa), \
            q * (0.07854 - 0.0061592 * aoa + 0.000621408 * aoa**2)
        g = mu / r**2
        return np.array([
            v * np.sin(gamma),
            v / r * np.cos(gamma) * np.sin(psi) / np.cos(theta),
            v / r * np.cos(gamma) * np.cos(psi),
            -drag / m - g * np.sin(gamma),
            lift / (m * v) * np.cos(bank * deg) + np.cos(gamma) * (v / r - g / v),
            lift * np.sin(bank * deg) / (m * v * np.cos(gamma))
            + v / (r * np.cos(theta)) * np.cos(gamma) * np.sin(psi) * np.sin(theta)])

    x0 = np.array([260000.0, 0.0, 0.0, 25600.0, -deg, np.pi / 2])
    return rates, (lambda x: x[0] - 80000.0), x0


def lagrange_at(points: np.ndarray, s: float) -> np.ndarray:
    """The Lagrange basis through `points`, evaluated at s."""
    basis = np.ones(points.size)
    for j in range(points.size):
        for r in range(points.size):
            if r != j:
                basis[j] *= (s - points[r]) / (points[j] - points[r])
    return basis
