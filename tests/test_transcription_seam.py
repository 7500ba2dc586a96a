"""The transcription seam (issue 22): a study reaches its scheme only through the
`Transcription` interface, chosen from the registry schemes.SCHEMES by `transcription.method`
(issue 34: a registered scheme is selected from a file, and `show` names it), and IPOPT
only through the scheme-free `NlpPolicy`. A scheme written in one class below (Radau that
counts what it is asked) is the one every solve, refinement and estimate of a sweep goes
through; its result is still the linear-tangent optimum."""

import pytest
from conftest import PROBLEMS
from test_optima import zermelo_analytic_x1

from cdoc_cli._model.schemes import SCHEMES, Scheme
from cdoc_cli._model.spec import Overrides, load_spec, resolve
from cdoc_cli._numerics.radau import RadauTranscription
from cdoc_cli._numerics.transcription import Transcription
from cdoc_cli._studies.study import Study

ASKED: list[str] = []


class Counting(RadauTranscription):
    """A scheme: Radau, recording each call a study makes of it."""

    def solve(self, alpha, warm=None, parameters=None, start=None):
        ASKED.append("solve")
        return super().solve(alpha, warm=warm, parameters=parameters, start=start)

    def estimate(self, solution):
        ASKED.append("estimate")
        return super().estimate(solution)

    def control_law(self, solution):
        ASKED.append("control_law")
        return super().control_law(solution)


def test_a_study_goes_through_the_scheme_it_is_given(monkeypatch, tmp_path):
    monkeypatch.setitem(SCHEMES, "counting", Scheme("counting", "Radau, counting its calls",
                                                    lambda: Counting))
    ASKED.clear()
    text = (PROBLEMS / "zermelo.yaml").read_text().replace("method: radau", "method: counting")
    assert "method: counting" in text
    path = tmp_path / "zermelo.yaml"
    path.write_text(text)
    study = Study(resolve(load_spec(path), Overrides(alpha=[0.0], segments=10), str(path)))
    assert isinstance(study.transcription, Counting)
    solution = study.solve(0.0)
    assert solution.status == "solved"
    assert solution.J == pytest.approx(-zermelo_analytic_x1(10.0), rel=1e-7)
    assert {"solve", "estimate"} <= set(ASKED)
    law = study.transcription.control_law(solution)
    assert law.apply(1.5, None, 0.0) == 1.5  # open loop: u_ref itself


def test_a_scheme_must_implement_the_whole_interface():
    class Half(Transcription):
        def solve(self, alpha, warm=None, parameters=None, start=None):
            raise NotImplementedError

    with pytest.raises(TypeError, match="abstract"):
        Half()  # type: ignore[abstract]


def test_show_names_the_scheme_and_an_unknown_one_is_refused(monkeypatch, tmp_path, cli):
    import cdoc_cli as cdoc

    monkeypatch.setitem(SCHEMES, "counting", Scheme("counting", "Radau, counting its calls",
                                                    lambda: Counting))
    text = (PROBLEMS / "zermelo.yaml").read_text()
    (tmp_path / "counting.yaml").write_text(text.replace("method: radau", "method: counting"))
    assert "transcription: Radau, counting its calls (counting)" in \
        cdoc.load(tmp_path / "counting.yaml").describe()
    assert "transcription: hp Legendre-Gauss-Radau collocation (radau)" in \
        cdoc.load(PROBLEMS / "zermelo.yaml").describe()
    (tmp_path / "unknown.yaml").write_text(text.replace("method: radau", "method: trapezoid"))
    code, _, err = cli("show", tmp_path / "unknown.yaml")
    assert code == 2 and "transcription.method" in err and "'radau'" in err
