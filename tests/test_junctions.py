"""Switches on free junctions (issue 23, corners.py): a bang-bang switch is located by a
breakpoint that the NLP moves, not smeared over ever smaller segments. Every number is
checked against a closed form or Pontryagin's conditions solved here with scipy."""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import minimize
from test_published import PUBLISHED

from cdoc_cli._model.spec import Overrides, load_spec, resolve
from cdoc_cli._numerics.corners import place_junctions
from cdoc_cli._numerics.mesh import Mesh
from cdoc_cli._numerics.radau_basis import radau_layout
from cdoc_cli._studies.study import Study


def study_of(name: str, **overrides) -> Study:
    path = PUBLISHED / f"{name}.yaml"
    return Study(resolve(load_spec(path), Overrides(**overrides), str(path)), str(path))


def test_a_radau_point_on_a_breakpoint_keeps_the_control_of_the_segment_it_ends():
    # u = +1 on the first segment, -1 on the second: interpolated onto a finer mesh with
    # the same breakpoint, the Radau point at t = 1 (the first segment's last) stays +1.
    mesh = radau_layout(Mesh([0.0, 1.0, 2.0], 3))
    U = np.concatenate([np.ones(3), -np.ones(3)])[None, :]
    Z = np.zeros((1, mesh.node_count))
    finer = radau_layout(Mesh([0.0, 1.0, 2.0], 5))
    _, values = mesh.interpolate(Z, U, finer)
    assert values[0, finer.points(0)] == pytest.approx([1.0] * 5, abs=1e-14)
    assert values[0, finer.points(1)] == pytest.approx([-1.0] * 5, abs=1e-14)


def test_a_free_junction_off_the_switch_moves_onto_it():
    # Rest-to-rest minimum time over a distance 1 (Bryson and Ho 7.2): u = +1 until
    # t = 1, then -1, tf = 2. A junction guessed at 0.7 of the guessed horizon lands on
    # the switch, and the four segments of degree 4 give tf to IPOPT's tolerance.
    study = study_of("min_time_double_integrator")
    mesh = Mesh([0.0, 0.3, 0.6, 1.0, 1.5], 4, free=[2])
    solution = study.transcription_on(mesh).solve(0.0)
    assert solution.status == "solved"
    assert solution.J == pytest.approx(2.0, abs=1e-7)
    assert solution.mesh.boundaries[2] == pytest.approx(1.0, abs=1e-6)
    # without the junction, the same mesh smears the switch and misses tf by 7e-3
    smeared = study.transcription_on(Mesh([0.0, 0.3, 0.6, 1.0, 1.5], 4)).solve(0.0)
    assert abs(smeared.J - 2.0) > 1e-3


def test_refinement_puts_the_switch_on_a_junction_with_few_points():
    # The farthest a double integrator goes in tf = 2 arriving at v = 0.3: the switch is
    # at ts = (tf + vf) / 2 = 1.15 and J* = -1.2775 (problems/published/bang_bang.yaml).
    # h-refinement alone needed 122 points for 1e-6; one junction on the switch, 84.
    solution = study_of("bang_bang").solve(0.0)
    assert solution.status == "solved", solution.message
    assert solution.J == pytest.approx(-1.2775, abs=1e-6)
    junctions = solution.mesh.boundaries[list(solution.mesh.free)]
    assert junctions == pytest.approx([1.15], abs=1e-6)
    assert solution.layout.control_count <= 90


def test_minimum_fuel_gets_a_junction_on_each_switch():
    # Bang-off-bang: u = +1 until tau, 0, then -1 from 3 - tau, tau (3 - tau) = 1
    # (problems/published/min_fuel.yaml): h-refinement alone needed 202 points.
    solution = study_of("min_fuel").solve(0.0)
    tau = (3.0 - math.sqrt(5.0)) / 2.0
    assert solution.status == "solved", solution.message
    assert solution.J == pytest.approx(2.0 * tau, abs=1e-6)
    junctions = solution.mesh.boundaries[list(solution.mesh.free)]
    assert junctions == pytest.approx([tau, 3.0 - tau], abs=1e-5)
    assert solution.layout.control_count <= 100


def test_ringing_on_bounds_is_no_switch():
    # A control that touches each bound at one point only (as on a singular arc, where
    # the direct method's control rings) gets no junction: that is left to h-refinement.
    study = study_of("bang_bang")
    solution = study.transcription.solve(0.0)
    U = np.zeros_like(solution.U)
    U[0, ::7] = 1.0
    U[0, 3::7] = -1.0
    from dataclasses import replace
    assert place_junctions(study.problem, replace(solution, U=U)) is solution.mesh


# -- the desensitized minimum-time problem of issue 23 ----------------------------------

def desensitized_optimum(alpha: float) -> tuple[float, float, float]:
    """(J = tf, J_s, mu(t0)) of problems/published/desensitized_min_time.yaml (below)."""
    _, tf, J_s, mu0 = pontryagin(alpha)
    return tf, J_s, mu0


def pontryagin(alpha: float) -> tuple[tuple[float, float], float, float, float]:
    """((t1, t2), tf, J_s, mu(t0)) of problems/published/desensitized_min_time.yaml from
    Pontryagin's conditions on the augmented problem: u = +1 on [0, t1], the singular arc
    u = C / (tf - t)^4 with C = (tf - t2)^4 on [t1, t2], u = -1 on [t2, tf] (t1 = t2 is
    bang-bang); mu is then C / (tf - t)^2 on the arc and (tf - t)^2 after it. The three
    times are chosen by SLSQP to reach x = 0.875, v = 0.5 at least cost."""

    def velocity(t, t1, t2, tf):
        C = (tf - t2) ** 4
        if t <= t1:
            return t
        if t <= t2:
            return t1 + C / 3.0 * ((tf - t) ** -3 - (tf - t1) ** -3)
        return velocity(t2, t1, t2, tf) - (t - t2)

    def mu(t, t1, t2, tf):
        C = (tf - t2) ** 4
        if t >= t2:
            return (tf - t) ** 2
        if t >= t1:
            return C / (tf - t) ** 2
        return C / (tf - t1) ** 2 + (tf - t1) ** 2 - (tf - t) ** 2

    def pieces(q, f):
        t1, t2, tf = q
        return sum(quad(f, a, b, epsabs=1e-14, epsrel=1e-13)[0]
                   for a, b in ((0.0, t1), (t1, t2), (t2, tf)) if b > a)

    def terminal(q):
        return [pieces(q, lambda t: velocity(t, *q)) - 0.875, velocity(q[2], *q) - 0.5]

    def cost(q):
        return q[2] + alpha * pieces(q, lambda t: mu(t, *q) ** 2)

    start = [0.69, 1.33, 1.61] if alpha > 1.0 else [1.0, 1.0, 1.5]
    result = minimize(cost, start, method="SLSQP", options={"ftol": 1e-15, "maxiter": 500},
                      constraints=[{"type": "eq", "fun": terminal},
                                   {"type": "ineq", "fun": lambda q: q[1] - q[0]}])
    assert result.success and np.max(np.abs(terminal(result.x))) < 1e-12
    t1, t2, tf = (float(value) for value in result.x)
    return (t1, t2), tf, float(cost(result.x)), float(mu(0.0, *result.x))


def test_the_singular_arc_is_found_where_pontryagin_puts_it():
    # At alpha = 2 the arc [t1, t2] opens between the bangs; at alpha = 0 there is a
    # switch (smeared over a segment on this mesh) and no arc. The row names the arc; its
    # ends are the last collocation points on a bound, so within one segment of t1, t2.
    from cdoc_cli._numerics.singular import affine_controls, singular_arcs

    study = study_of("desensitized_min_time", segments=30, degree=8, refine=False)
    assert affine_controls(study.augmented) == [0]
    bang, singular = study.sweep([0.0, 2.0])
    assert "singular" not in bang.message
    assert not singular_arcs(study.problem, bang, [0])
    (t1, t2), tf, _, _ = pontryagin(2.0)
    arcs = singular_arcs(study.problem, singular, [0])
    assert len(arcs) == 1 and arcs[0].control == "u"
    width = singular.tf / 30
    assert abs(arcs[0].start - t1) < width and abs(arcs[0].end - t2) < width
    assert f"singular arc (H linear in the control, the control inside its bounds): " \
        f"{arcs[0].describe()}" in singular.message


def test_a_control_inside_sines_is_never_singular():
    # Zermelo's heading enters through sin and cos: H_uu is not zero, no arc is looked for
    from conftest import ROOT

    from cdoc_cli._numerics.singular import affine_controls

    path = ROOT / "problems" / "zermelo.yaml"
    study = Study(resolve(load_spec(path), Overrides(), str(path)), str(path))
    assert affine_controls(study.augmented) == []


def test_the_desensitized_optimum_is_what_pontryagin_says():
    # Up to alpha = 1 it is bang-bang, switch at 1, tf = 1.5: J_s = 1.5 + alpha 329/480.
    tf, J_s, mu0 = desensitized_optimum(1.0)
    assert (tf, J_s, mu0) == pytest.approx((1.5, 1.5 + 329 / 480, -1.75), abs=1e-9)
    tf, J_s, _ = desensitized_optimum(2.0)  # a singular arc: a longer, less sensitive path
    assert tf > 1.6 and J_s < 1.5 + 2 * 329 / 480


@pytest.mark.slow
def test_the_desensitized_sweep_is_solved_to_its_tolerance():
    study = study_of("desensitized_min_time", segments=30, degree=8)  # the report's mesh
    solutions = study.sweep([0.0, 1.0, 2.0])
    for solution in solutions:
        tf, J_s, mu0 = desensitized_optimum(solution.alpha)
        assert solution.status == "solved", solution.message
        assert solution.J == pytest.approx(tf, rel=1e-6)
        assert solution.J_s == pytest.approx(J_s, rel=1e-6)
        assert solution.mu0[0] == pytest.approx(mu0, rel=1e-6)
    # the two bang-bang alphas: one junction on the switch, near the file's 240 points
    for solution in solutions[:2]:
        assert solution.mesh.boundaries[list(solution.mesh.free)] == \
            pytest.approx([1.0], abs=1e-5)
        assert solution.layout.control_count <= 260


# -- a bound exit just after a breakpoint ------------------------------------------------

@pytest.mark.slow
def test_a_bound_exit_inside_a_segment_is_refined_not_believed():
    # On 20 segments the control leaves u = -5 inside the first segments, where its
    # polynomial passes the bound between the collocation points; J and the degree + 2
    # check agreed, and the row said `solved` 1.5e-5 from the answer. The replay of the
    # control held to its bounds disagrees with J, so refinement goes on where the
    # polynomial passes its bound. Reference: the same file at tolerance 1e-8 (a second
    # discretisation, 65 segments), which every alpha must meet within 2e-6 (the
    # tolerance is 1e-6; the last factor is the smearing both degrees share).
    from conftest import ROOT

    path = ROOT / "tests" / "problems" / "damped_limit.yaml"

    def swept(**overrides):
        spec = resolve(load_spec(path), Overrides(**overrides), str(path))
        return Study(spec, str(path)).sweep([0.0, 10.0])

    reference = swept(segments=40, tolerance=1e-8)
    assert all(s.status == "solved" for s in reference)
    for segments in (40, 20):
        for solution, exact in zip(swept(segments=segments), reference):
            assert solution.status in ("solved", "inaccurate")
            if solution.status == "solved":
                assert solution.J == pytest.approx(exact.J, abs=2e-6)
                assert solution.mu0[0] == pytest.approx(exact.mu0[0], abs=2e-6)
