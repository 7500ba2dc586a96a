"""Published problems with known optima, solved from files that give no mesh: refinement
must reach the optimum's digits, and no row may say `solved` when it is not that close.

Each reference comes from outside cdoc: a closed form (derived in the problem file's
header and recomputed here), the Riccati equation, or the linear-tangent law, each
integrated or solved independently with scipy."""

import math
from functools import cache

import numpy as np
import pytest
from conftest import ROOT, riccati_cost
from scipy.optimize import fsolve
from test_optima import zermelo_analytic_x1

from cdoc_cli._model.spec import Overrides, load_spec, resolve
from cdoc_cli._studies.study import Study

PUBLISHED = ROOT / "problems" / "published"
TOLERANCE = 1e-8


def hypersensitive_cost(tf=10000.0, x0=1.5, xf=1.0) -> float:
    """J of the linear hyper-sensitive problem in closed form (u = -lambda):
    x = A exp(r (t - tf)) + B exp(-r t), lambda = -(1 + r) A exp(r (t - tf))
    + (r - 1) B exp(-r t), r = sqrt(2); the exponentials are scaled so nothing overflows."""
    r = math.sqrt(2.0)
    small = math.exp(-r * tf)
    A, B = np.linalg.solve([[small, 1.0], [1.0, small]], [x0, xf])
    square = (1 - math.exp(-2 * r * tf)) / (2 * r)  # integral of exp(2 r (t - tf)), of exp(-2 r t)
    cross = tf * small  # integral of exp(r (t - tf)) exp(-r t)
    x2 = A**2 * square + B**2 * square + 2 * A * B * cross
    lam2 = ((1 + r) * A) ** 2 * square + ((r - 1) * B) ** 2 * square \
        - 2 * (1 + r) * (r - 1) * A * B * cross
    return 0.5 * (x2 + lam2)


def catenary_energy(a=1.0, b=3.0, length=4.0) -> float:
    """The hanging chain's potential energy on its catenary x = c cosh((t - d) / c) + e:
    c and d from the length and the end heights (fsolve), e from x(0) = a."""
    def equations(z):
        c, d = z
        arc = c * (math.sinh((1 - d) / c) - math.sinh(-d / c))
        rise = c * (math.cosh((1 - d) / c) - math.cosh(-d / c))
        return [arc - length, rise - (b - a)]

    c, d = fsolve(equations, [0.5, 0.3], xtol=1e-13)
    e = a - c * math.cosh(-d / c)
    cosh_squared = 0.5 * (1 + 0.5 * c * (math.sinh(2 * (1 - d) / c) - math.sinh(-2 * d / c)))
    return c * cosh_squared + e * length


def dido_area(length=1.2, chord=1.0) -> float:
    """The largest area under a curve of `length` over `chord`: the circular arc of
    half-angle theta, sin(theta) / theta = chord / length (brentq)."""
    from scipy.optimize import brentq

    theta = brentq(lambda t: math.sin(t) / t - chord / length, 1e-6, math.pi - 1e-9,
                   xtol=1e-15)
    radius = length / (2 * theta)
    return radius**2 * (theta - math.sin(theta) * math.cos(theta))


def vanderpol_cost(eps=1.0, tf=2.0) -> float:
    """J of the Van der Pol problem from its Pontryagin boundary-value problem: u = -l2,
    l1' = -x1 + l2 (2 eps x1 x2 + 1), l2' = -x2 - l1 - eps l2 (1 - x1^2), x(0) = (1, 0),
    l(tf) = 0, solved with scipy's solve_bvp and J integrated with quad."""
    from scipy.integrate import quad, solve_bvp

    def rates(t, y):
        x1, x2, l1, l2 = y
        return np.vstack([x2, eps * (1 - x1**2) * x2 - x1 - l2,
                          -x1 + l2 * (2 * eps * x1 * x2 + 1), -x2 - l1 - eps * l2 * (1 - x1**2)])

    t = np.linspace(0.0, tf, 400)
    path = solve_bvp(rates, lambda a, b: np.array([a[0] - 1, a[1], b[2], b[3]]), t,
                     np.zeros((4, t.size)), tol=1e-10, max_nodes=100000)
    assert path.status == 0, path.message

    def running(s):
        x1, x2, _, l2 = path.sol(s)
        return 0.5 * (x1**2 + x2**2 + l2**2)

    return quad(running, 0.0, tf, epsabs=1e-14, epsrel=1e-13, limit=500)[0]


REFERENCES = {
    "bryson_denham": lambda: 4.0,  # 4 / (9 l), l = 1/9
    "singular_arc": lambda: 1.0 / 3.0,
    "bang_bang": lambda: -1.2775,
    "hypersensitive": hypersensitive_cost,
    "hanging_chain": catenary_energy,
    "lqr_riccati": lambda: riccati_cost(-1.0, 1.0),
    "zermelo_linear_tangent": lambda: -zermelo_analytic_x1(),
    "min_energy": lambda: 6.0,  # u = 6 - 12 t
    "dido": lambda: -dido_area(),
    "riccati_tanh": lambda: math.tanh(1.0) / 2,  # P(t) = tanh(1 - t)
    # free final time (issue 12): yapss' brachistochrone quotes 0.312480130708665
    "brachistochrone": lambda: math.sqrt(math.pi / 32.174),  # the cycloid to its bottom
    "min_time_double_integrator": lambda: 2.0,  # bang-bang, switch at tf / 2
    # u = +1 then -1 switching at t = 1 reaches x = 0.875, v = 0.5 at tf = 1.5 (the
    # desensitized sweep itself is checked in tests/test_junctions.py)
    "desensitized_min_time": lambda: 1.5,
    "min_fuel": lambda: 3.0 - math.sqrt(5.0),  # bang-off-bang, 2 tau, tau (3 - tau) = 1
    # control-toolbox/CTDirect.jl, test/problems/goddard.jl: obj = 1.01257 (r(tf), maximised)
    "goddard": lambda: -1.01257,
    # Betts, Practical Methods for Optimal Control, 3rd ed., example 10.54, as quoted by
    # opty's example: x(tf) = 1248.03103 (maximised)
    "hang_glider": lambda: -1248.03103,
    # control-toolbox/CTDirect.jl, test/problems/vanderpol.jl quotes 1.047921 (its grid)
    "vanderpol": vanderpol_cost,
    # control-toolbox/CTDirect.jl, test/problems/robbins.jl: obj = 19.4 (three digits)
    "robbins": lambda: 19.4,
    # stevenrhall/yapss, tests/examples/test_orbit_raising.py: J = -1.5252777 (r(tf)
    # maximised, to 3e-8 on its meshes); Bryson and Ho give 1.525
    "orbit_raising": lambda: -1.5252777,
    # the same in km from a 300 km orbit: J = -1.5252777 r0, r0 = 6678.137 km
    "orbit_raising_km": lambda: -1.5252777 * 6678.137,
    # Betts, Practical Methods for Optimal Control and Estimation Using Nonlinear
    # Programming, 2nd ed., section 6.1 (dymos' examples/shuttle_reentry/test quotes it):
    # the largest crossrange theta(tf) = 34.1412 deg, maximised
    "shuttle_reentry": lambda: -math.radians(34.1412),
}

# Problems whose optimal control has corners no polynomial fits (the Goddard rocket's
# boundary and singular arcs): the tolerance refinement is asked for, and how close J must
# come to the reference (here the reference's own last digit, 1e-5). Robbins' optimum is
# quoted to three digits and its contacts accumulate, so it is refined to 1e-6 only. The
# hang glider needs 1357 points and 50 s for 1e-8: it is refined to 1e-6 and must still
# come within two units of the reference's last digit.
LOOSER = {"goddard": (3e-5, 1e-5), "robbins": (1e-6, 0.05), "hang_glider": (1e-6, 2e-5),
          # yapss quotes orbit raising to 7 decimals
          "orbit_raising": (1e-8, 5e-8), "orbit_raising_km": (1e-8, 5e-8 * 6678.137),
          # Betts quotes the crossrange to 1e-4 degrees
          "shuttle_reentry": (1e-8, math.radians(5e-5))}


# Multi-phase published problems (docs/phases.md), solved through cdoc.load.
PHASED = {
    # Betts, Practical Methods, 2nd ed., example 6.15, as ASSET's doc/examples/Delta3.rst
    # quotes it: m(tf) = 7529.712 kg (maximised)
    "delta_iii_ascent": lambda: -7529.712,
    # stevenrhall/yapss, tests/examples/test_goddard_problem_3_phase.py: h(tf) =
    # 18550.8718638 ft (maximised), asserted to 1e-8
    "goddard_three_phase": lambda: -18550.8718638,
}
# stevenrhall/yapss, tests/examples/test_delta_iii_ascent.py asserts 7529.712287 kg to 1e-8
# on its 5 x 5 mesh a phase. The optimum lies 1.2e-4 kg (1.6e-8) above that: cdoc's J
# agrees to 1.2e-7 kg on 10 x 6, 20 x 6, 40 x 6 and 20 x 10 meshes with IPOPT at 1e-11
# (7529.7124092 to 7529.7124093), so yapss's value is held to 2e-8.
YAPSS_DELTA_III = -7529.712287


def tolerances(name: str, reference: float) -> tuple[float, float]:
    """(the refinement tolerance, the allowed |J - reference|) of a published problem."""
    return LOOSER.get(name, (TOLERANCE, TOLERANCE * max(1.0, abs(reference))))


def test_every_published_problem_has_a_reference():
    assert sorted([*REFERENCES, *PHASED]) == sorted(p.stem for p in PUBLISHED.glob("*.yaml"))


def test_the_references_are_what_the_literature_says():
    # COPS 3.0 (Dolan, More and Munson 2004) lists 5.06852 for the hanging chain on its
    # own discretisation (100 to 800 points), within 5e-5 of the catenary; the
    # infinite-horizon limit of the hyper-sensitive cost is (sqrt 2 - 1) x0^2 / 2
    # + (sqrt 2 + 1) xf^2 / 2.
    assert catenary_energy() == pytest.approx(5.06852, abs=5e-5)
    assert vanderpol_cost() == pytest.approx(1.047921, abs=2e-4)  # CTDirect.jl's grid
    assert REFERENCES["brachistochrone"]() == pytest.approx(0.312480130708665, rel=1e-14)
    r = math.sqrt(2.0)
    assert hypersensitive_cost() == pytest.approx((r - 1) * 1.5**2 / 2 + (r + 1) / 2,
                                                  rel=1e-12)


@cache
def solved(name: str, tolerance: float, refine: bool = True):
    path = PUBLISHED / f"{name}.yaml"
    spec = resolve(load_spec(path), Overrides(tolerance=tolerance, refine=refine), str(path))
    assert "segments" not in path.read_text()  # from no mesh at all: the default 20 x 4
    return Study(spec, str(path)).sweep([0.0])[0]


# the refinements that take 7-20 s each run in .ci/run's slow pass, not the default one
SLOW = {"goddard", "hypersensitive", "hang_glider", "shuttle_reentry"}


@pytest.mark.parametrize("name", [pytest.param(name, marks=pytest.mark.slow) if name in SLOW
                                  else name for name in sorted(REFERENCES)])
def test_refinement_reaches_the_published_optimum(name):
    reference = REFERENCES[name]()
    tolerance, allowed = tolerances(name, reference)
    solution = solved(name, tolerance)
    assert solution.status == "solved", solution.message
    assert solution.error_estimate <= tolerance
    assert solution.J == pytest.approx(reference, abs=allowed)


@pytest.mark.parametrize("tolerance", [1e-6, TOLERANCE])
@pytest.mark.parametrize("name", sorted(REFERENCES))
def test_a_fixed_coarse_mesh_never_claims_digits_it_lacks(name, tolerance):
    solution = solved(name, tolerance, refine=False)
    reference = REFERENCES[name]()
    assert solution.mesh.describe() == "20 segments x degree 4 = 80 collocation points"
    if solution.status == "solved":  # then J is as close as the tolerance says
        assert abs(solution.J - reference) <= tolerance * max(1.0, abs(reference))
    else:
        assert solution.status == "inaccurate" and "error estimate" in solution.message


@pytest.mark.parametrize("segments", [100, 300, pytest.param(1000, marks=pytest.mark.slow)])
def test_mu0_near_an_inactive_constraint_is_the_unconstrained_one(segments):
    # Issue 11, item 4: the polish (Transcription.polish) removes the inequalities the
    # solution does not touch and solves again, so the barrier no longer biases mu.
    import yaml

    from cdoc_cli._model.spec import parse_spec

    path = ROOT / "tests" / "problems" / "near_constraint.yaml"
    data = yaml.safe_load(path.read_text())
    mu0 = {}
    for constrained in (True, False):
        if not constrained:
            data.pop("constraints")
        spec = resolve(parse_spec(data, str(path)), Overrides(segments=segments), str(path))
        solution = Study(spec).sweep([0.0])[0]
        assert solution.converged
        mu0[constrained] = solution.mu0[0]
    assert mu0[True] == pytest.approx(mu0[False], rel=1e-3)


def test_the_degree_check_sees_a_switch_smeared_inside_a_segment():
    # Minimum fuel on the uniform 20 x 4 mesh: both switches, at tau = (3 - sqrt 5) / 2
    # and 3 - tau, fall inside segments. Solved again with degree + 2, J moves by far more
    # than the tolerance, and the segments where the two controls differ most are the two
    # that hold the switches.
    path = PUBLISHED / "min_fuel.yaml"
    spec = resolve(load_spec(path), Overrides(refine=False), str(path))
    study = Study(spec, str(path))
    solution = study.transcription.solve(0.0)
    assert study.transcription.touches_an_inequality(solution)
    check = study.refinement().degree_check(solution)
    assert not check.holds and "J moves by" in check.reason
    tau = (3.0 - math.sqrt(5.0)) / 2.0
    flagged = np.flatnonzero(check.errors)
    boundaries = solution.mesh.boundaries
    switches = {int(np.searchsorted(boundaries, t)) - 1 for t in (tau, 3.0 - tau)}
    assert switches <= set(flagged.tolist()) and len(flagged) <= 6, flagged
    assert abs(solution.J - REFERENCES["min_fuel"]()) > 1e-5  # what it saw: J is off


def test_the_degree_check_is_skipped_where_no_inequality_is_active():
    # The scalar LQR has no bounds at all: nothing can switch, so no second solve.
    spec = load_spec(ROOT / "problems" / "lqr_b.yaml")
    study = Study(spec)
    solution = study.transcription.solve(0.0)
    assert not study.transcription.touches_an_inequality(solution)
    assert study.refinement().degree_check(solution).holds


def test_the_polish_keeps_the_bounds_of_a_direction_without_curvature():
    # Minimum fuel is linear in its controls: with the untouched bounds of up and un
    # removed, IPOPT's polish steps ran off to J = -4e9 at seconds an iteration. Their
    # bounds stay, so there is nothing to polish; x^2 in a cost gives x curvature.
    import yaml

    from cdoc_cli._model.spec import parse_spec

    path = PUBLISHED / "min_fuel.yaml"
    spec = resolve(load_spec(path), Overrides(refine=False, segments=80), str(path))
    transcription = Study(spec, str(path)).transcription
    solution = transcription.solve(0.0)
    w = np.asarray(solution.warm["x"]).ravel()
    par = np.concatenate([[0.0], transcription.problem.p0])
    flat = transcription.policy.flat(w, par, solution.warm["lam_g"])
    controls = slice(transcription.nz * transcription.layout.node_count, w.size)
    assert flat[controls].all()
    assert transcription.polish(solution) is solution
    near = ROOT / "tests" / "problems" / "near_constraint.yaml"
    study = Study(parse_spec(yaml.safe_load(near.read_text()), str(near)))
    solution = study.transcription.solve(0.0)
    w = np.asarray(solution.warm["x"]).ravel()
    par = np.concatenate([[0.0], study.problem.p0])
    flat = study.transcription.policy.flat(w, par, solution.warm["lam_g"])
    nz, nodes = study.transcription.nz, study.transcription.layout.node_count
    # x (row 0 of Z, stored node by node) has curvature at every collocation point; x(t0)
    # is fixed, and x(tf) carries no quadrature weight in Radau collocation
    assert not flat[nz:nz * (nodes - 1):nz].any()


@pytest.mark.parametrize("segments", [40, 80])
def test_many_active_bounds_do_not_leave_ipopts_gap_in_a_solved_j(segments):
    # Minimum fuel from a uniform start: hundreds of collocation points sit on the bounds
    # of up and un. IPOPT's barrier and its 1e-8 bound relaxation left J 1.1e-6 and 1.9e-6
    # above J* = 3 - sqrt 5 at tolerance 1e-6, and the rows said `solved`; the gap is now
    # tightened away (Refinement._tightened: a gap past half the tolerance is brought to a
    # tenth of it), so `solved` means within the tolerance again. Since the switches sit
    # on free junctions (corners.py) far fewer points are on the bounds, and the gap left,
    # 2.6e-7 on 40 segments, is under the half that is tightened.
    path = PUBLISHED / "min_fuel.yaml"
    spec = resolve(load_spec(path), Overrides(segments=segments, tolerance=1e-6), str(path))
    solution = Study(spec, str(path)).sweep([0.0])[0]
    assert solution.status == "solved", solution.message
    assert abs(solution.J - REFERENCES["min_fuel"]()) <= 5e-7


@pytest.mark.slow
def test_the_delta_iii_ascent_reaches_betts_final_mass_from_no_mesh():
    import cdoc_cli as cdoc

    path = PUBLISHED / "delta_iii_ascent.yaml"
    assert "segments" not in path.read_text()  # every phase from the default 20 x 4
    solution = cdoc.load(path, tolerance=TOLERANCE).solve(0.0)
    assert solution.status == "solved", solution.message
    assert solution.error_estimate <= TOLERANCE
    assert solution.J == pytest.approx(PHASED["delta_iii_ascent"](), abs=5e-4)  # Betts' digit
    assert solution.J == pytest.approx(YAPSS_DELTA_III, rel=2e-8)
    assert solution.joins == pytest.approx([75.2, 150.4, 261.0], abs=1e-12)
    # m(tf) falls at a fixed rate: for the solved control held fixed it does not see CD
    assert abs(solution.mu0[0]) <= 1e-9


def test_the_three_phase_goddard_reaches_yapss_altitude_from_no_mesh():
    # boost to the singular surface (an event join), the singular arc held by S' = 0 (a
    # path equality), the coast to the free tf; every phase from the default 20 x 4
    import cdoc_cli as cdoc

    path = PUBLISHED / "goddard_three_phase.yaml"
    assert "segments" not in path.read_text()
    problem = cdoc.load(path, tolerance=TOLERANCE)
    solution = problem.solve(0.0)
    assert solution.status == "solved", solution.message
    assert solution.J == pytest.approx(PHASED["goddard_three_phase"](), rel=TOLERANCE)
    boost, singular, coast = solution.phases
    assert boost.U[0] == pytest.approx(193.044, abs=1e-12)  # full thrust, then
    assert 0.01 * 193.044 < float(np.min(singular.U)) < float(np.max(singular.U)) < \
        0.99 * 193.044  # a singular arc inside its bounds, then
    assert coast.U[0] == pytest.approx(0.0, abs=1e-12)  # the engine off
    t = np.linspace(singular.mesh.t0, singular.tf, 50)  # S = 0 all along the arc
    h, v, m = singular.states_at(t)[:3]
    drag = 5.49153484923381010e-05 * v**2 * np.exp(-h / 23800.0)
    assert np.max(np.abs(m * 32.174 - (1 + v / 1580.9425279876559) * drag)) < 1e-6
    # apogee: v(tf) = 0, to what J resolves of it (h falls by v^2 / 2g there: 0.1 ft/s
    # costs 2e-4 ft, 1e-8 of h)
    assert coast.states_at(np.array([coast.tf]))[1, 0] == pytest.approx(0.0, abs=0.1)
