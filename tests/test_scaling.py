"""Automatic scaling of the NLP (issue 33, item 1) and unwrapped angles.

The references come from outside the code under test: yapss's orbit-raising optimum
and Betts' Space Shuttle entry (tests/test_published.py cites both) in several systems of
units, IPOPT's own multipliers of an NLP solved as written, and the periodicity of sin
and cos."""

import casadi as cs
import numpy as np
import pytest
from conftest import ROOT

from cdoc_cli._model.spec import Overrides, load_spec, resolve
from cdoc_cli._numerics.nlp_policy import NlpPolicy, SolverOptions
from cdoc_cli._numerics.periodic import unwrapped
from cdoc_cli._numerics.scaling import NlpScaling, named_scale
from cdoc_cli._studies.study import Study

PUBLISHED = ROOT / "problems" / "published"
R0 = 6678.137  # km: orbit_raising_km.yaml's unit of length
YAPSS_J = -1.5252777  # yapss, tests/examples/test_orbit_raising.py
BETTS_CROSSRANGE = np.radians(34.1412)  # Betts, Practical Methods, 2nd ed., section 6.1


def solved(name: str, scaling: str = "auto", refine: bool = True, folder=PUBLISHED):
    path = folder / f"{name}.yaml"
    spec = resolve(load_spec(path), Overrides(refine=refine), str(path))
    transcription = spec.transcription.model_copy(update={"scaling": scaling})
    spec = spec.model_copy(update={"transcription": transcription})
    return Study(spec, str(path)).sweep([0.0])[0]


def test_a_bounded_variable_is_measured_by_its_bounds_about_their_middle():
    # the entry's radius, 1.0048..1.0191 Earth radii, bounded by [1, 1.025]
    assert named_scale(1.0, 1.025, np.array([1.0191, 1.0048])) == (pytest.approx(0.025),
                                                                    pytest.approx(1.0125))


def test_bounds_far_wider_than_the_guess_are_no_scale():
    scale, shift = named_scale(0.0, 1e6, np.array([500.0, 1000.0]))
    assert (scale, shift) == (pytest.approx(500.0), pytest.approx(750.0))  # its spread
    assert named_scale(-np.inf, np.inf, np.array([3e3, 3e3])) == (3e3, 0.0)  # its size
    assert named_scale(-np.inf, np.inf, np.zeros(4)) == (1.0, 0.0)  # nothing known


def test_a_radius_is_measured_by_its_spread_not_its_size():
    # the shuttle's radius in feet: a guess from 21,162,900 down to 20,982,900 varies by
    # 0.85 % of its size; measured by its size (2e7) its co-states and defects drowned
    scale, shift = named_scale(20902900.0, np.inf, np.array([21162900.0, 20982900.0]))
    assert (scale, shift) == (pytest.approx(180000.0), pytest.approx(21072900.0))


def test_a_variable_of_about_unit_size_is_left_as_written():
    assert named_scale(0.0, 4.0, np.array([1.0, 3.0])) == (1.0, 0.0)
    assert named_scale(-np.inf, np.inf, np.array([2.0, 2.0])) == (1.0, 0.0)  # hanging chain's u


def test_a_file_scale_replaces_the_automatic_one():
    assert named_scale(1.0, 1.025, np.array([1.01]), override=0.5) == (0.5, pytest.approx(1.0125))
    assert named_scale(-np.inf, np.inf, np.array([7.0]), override=2.0) == (2.0, 0.0)


def test_the_scaled_nlp_gives_ipopts_own_point_and_multipliers():
    # min ((x0 - 3e4) / 1e4)^2 + ((x1 - 1e-4) / 1e-4)^2 s.t. x0 + 1e8 x1 >= 4e4,
    # 0 <= x0 <= 2.5e4: the bound and the constraint are active (x = 2.5e4, 1.5e-4)
    x = cs.SX.sym("x", 2)
    nlp = {"x": x, "p": cs.SX.sym("p", 0),
           "f": ((x[0] - 3e4) / 1e4) ** 2 + ((x[1] - 1e-4) / 1e-4) ** 2,
           "g": x[0] + 1e8 * x[1]}
    bounds = (np.array([0.0, -np.inf]), np.array([2.5e4, np.inf]), np.array([4e4]),
              np.array([np.inf]))
    options = SolverOptions(tol=1e-12, scaling="none")
    plain = NlpPolicy(nlp, *bounds, options).solve(np.zeros(0), start=np.array([1.0, 0.0]))
    scaling = NlpScaling(scale=np.array([1e4, 1e-4]), shift=np.array([1e4, 0.0]),
                         row_scale=np.array([1e4]))
    scaled = NlpPolicy(nlp, *bounds, options, scaling).solve(np.zeros(0),
                                                             start=np.array([1.0, 0.0]))
    assert plain.status == scaled.status == "solved"
    assert plain.w == pytest.approx([2.5e4, 1.5e-4], rel=1e-7)  # IPOPT relaxes bounds by 1e-8
    assert scaled.w == pytest.approx(plain.w, rel=1e-7)
    for key in ("lam_x", "lam_g"):
        assert np.asarray(scaled.warm[key]).ravel() == pytest.approx(
            np.asarray(plain.warm[key]).ravel(), rel=1e-6)


def test_orbit_raising_in_km_is_solved_as_the_nondimensional_one():
    # yapss's optimum in both systems of units; IPOPT on the km form as written gives up
    # (restoration_failed after 2,144 iterations on this machine), scaled it takes no
    # more than twice the iterations of the nondimensional form
    nondimensional, km = solved("orbit_raising"), solved("orbit_raising_km")
    assert nondimensional.status == km.status == "solved"
    assert nondimensional.J == pytest.approx(YAPSS_J, abs=5e-8)
    assert km.J / R0 == pytest.approx(nondimensional.J, rel=1e-8)
    assert km.iterations <= 2 * nondimensional.iterations
    as_written = solved("orbit_raising_km", scaling="none", refine=False)
    assert as_written.status != "solved"


def test_an_entry_written_with_its_radius_is_solved_as_the_hand_scaled_one():
    # issue 33's check: the entry as first written (the radius as a state, moving on 0.9 %
    # of its size) within twice the iterations of the form scaled by hand (84 against 79
    # here), J the same to 1e-8; as written, IPOPT stops at its acceptable level
    folder = ROOT / "tests" / "problems"
    radius = solved("shuttle_reentry_radius", folder=folder)
    by_hand = solved("shuttle_reentry_scaled", folder=folder)
    assert radius.status == by_hand.status == "solved"
    assert radius.iterations <= 2 * by_hand.iterations
    assert radius.J == pytest.approx(by_hand.J, rel=1e-8)
    assert radius.J == pytest.approx(-BETTS_CROSSRANGE, abs=1e-6)  # Betts' last digit
    as_written = solved("shuttle_reentry_radius", scaling="none", refine=False, folder=folder)
    assert as_written.status != "solved"


def test_scaling_changes_the_path_not_the_optimum():
    auto, none = solved("zermelo_linear_tangent"), solved("zermelo_linear_tangent", "none")
    assert auto.status == none.status == "solved"
    assert auto.J == pytest.approx(none.J, rel=1e-8)  # both within IPOPT's tolerance
    assert auto.mu0 == pytest.approx(none.mu0, rel=1e-6)


def test_an_angle_seen_through_sine_and_cosine_is_unwrapped():
    solution = solved("orbit_raising")
    beta = solution.U[0]
    assert np.max(np.abs(np.diff(beta))) < np.pi  # no whole turn between neighbours
    # the replayed control is the solved one: the check that confirms J passed
    assert "replayed control" not in solution.message


def test_unwrapping_moves_values_by_whole_turns_within_the_bounds():
    U = np.array([[0.1, 0.2 + 2 * np.pi, 0.3 - 4 * np.pi, 0.4]])
    free = unwrapped(U, [0], np.array([-np.inf]), np.array([np.inf]))
    assert free[0] == pytest.approx([0.1, 0.2, 0.3, 0.4])
    bounded = unwrapped(U, [0], np.array([0.0]), np.array([1.0]))
    assert bounded[0] == pytest.approx(free[0])
    tight = np.array([[3.0, -3.0]])  # unwrapped to [3.0, 3.28]: outside [-pi, pi]
    assert unwrapped(tight, [0], np.array([-np.pi]), np.array([np.pi]))[0] == \
        pytest.approx(tight[0])
