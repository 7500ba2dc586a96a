"""The compiled Monte-Carlo replay (issue 13, solver.compile): the same numbers as the
interpreted one, cached by the hash of its source, and never required."""

import numpy as np
import pytest
from conftest import ROOT

from cdoc_cli._model.spec import Overrides, load_spec, resolve
from cdoc_cli._numerics.control_law import OpenLoop
from cdoc_cli._replay.compiled import compiler
from cdoc_cli._studies.montecarlo import draw_parameters, replay_alpha
from cdoc_cli._studies.study import Study

needs_compiler = pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")


def setup(name, setting):
    path = ROOT / "problems" / f"{name}.yaml"
    spec = resolve(load_spec(path), Overrides(alpha=[100.0], segments=10), str(path))
    spec = spec.model_copy(update={"solver": spec.solver.model_copy(
        update={"compile": setting})})
    study = Study(spec, str(path))
    solution = study.sweep([100.0])[0]
    return spec, solution, draw_parameters(spec, 500, 3)


def replay(spec, solution, draws, folder):
    return replay_alpha(spec, OpenLoop(solution.control), draws,
                        solution.x0, None, None if folder is None else str(folder))


@needs_compiler
@pytest.mark.parametrize("name", ["zermelo", "lqr_b", "rocket_min_time"])
def test_compiled_replay_gives_the_interpreted_numbers(name, tmp_path):
    spec, solution, draws = setup(name, "always")
    interpreted = replay(spec, solution, draws, None)
    compiled = replay(spec, solution, draws, tmp_path)
    assert compiled[3].endswith("compiled") and not interpreted[3].endswith("compiled")
    assert compiled[6] == ""
    assert np.allclose(compiled[0], interpreted[0], rtol=1e-12, atol=0)
    assert np.allclose(compiled[1], interpreted[1], rtol=1e-12, atol=1e-300)
    # cached: a second replay loads each library instead of compiling again (a build
    # would replace the file, a new inode), and the load counts as a use (its mtime).
    # One library, or with a stop also one per piece degree for the stop's Newton step.
    libraries = sorted(tmp_path.glob("*.so"))
    degrees = len(set(solution.mesh.degrees) | {1})
    assert len(libraries) == (1 + degrees if spec.time.stop else 1)
    built = [library.stat() for library in libraries]
    again = replay(spec, solution, draws, tmp_path)
    assert sorted(tmp_path.glob("*.so")) == libraries and again[3].endswith("compiled")
    for library, before in zip(libraries, built):
        loaded = library.stat()
        assert loaded.st_ino == before.st_ino and loaded.st_mtime_ns >= before.st_mtime_ns
    assert np.array_equal(again[0], compiled[0])


def test_without_a_compiler_the_replay_is_interpreted(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-cdoc")
    spec, solution, draws = setup("zermelo", "always")
    result = replay(spec, solution, draws, tmp_path)
    assert not result[3].endswith("compiled") and "no C compiler" in result[6]
    assert np.all(np.isfinite(result[0])) and not list(tmp_path.glob("*.so"))


def test_auto_and_never_leave_small_runs_interpreted(tmp_path):
    for setting in ("auto", "never"):
        spec, solution, draws = setup("zermelo", setting)
        result = replay(spec, solution, draws, tmp_path)
        assert not result[3].endswith("compiled") and result[6] == ""
    assert not list(tmp_path.glob("*.so"))


@needs_compiler
def test_auto_leaves_a_source_too_large_to_pay(tmp_path):
    import casadi as cs

    from cdoc_cli._replay.compiled import compiled

    x = cs.SX.sym("x")
    function = cs.Function("square", [x], [x**2])
    missing, why = compiled(function, tmp_path, max_source=10)
    assert missing is None and "more than auto compiles" in why
    assert not list(tmp_path.glob("*.so"))
    square, why = compiled(function, tmp_path)
    assert why == "" and float(square(3.0)) == 9.0


@needs_compiler
def test_auto_compiles_a_replay_whose_work_pays_for_the_compile(tmp_path, monkeypatch):
    """auto weighs draws x collocation points x substeps against AUTO_WORK."""
    import cdoc_cli._replay.compiled as compiled_module

    spec, solution, draws = setup("zermelo", "auto")
    label = replay(spec, solution, draws, None)[3]  # gbs12x<substeps>, interpreted
    work = draws.shape[1] * solution.layout.control_count * int(label.split("x")[1])
    monkeypatch.setattr(compiled_module, "AUTO_WORK", work)
    assert replay(spec, solution, draws, tmp_path)[3] == label + " compiled"
    monkeypatch.setattr(compiled_module, "AUTO_WORK", work + 1)
    assert replay(spec, solution, draws, tmp_path / "b")[3] == label


def test_the_compiled_source_holds_each_segment_once(tmp_path):
    """The compiled replay calls one C function per distinct segment instead of inlining
    every segment: each further segment adds a call, not a segment's arithmetic."""
    import casadi as cs

    from cdoc_cli._replay.fastreplay import _build

    spec, solution, _ = setup("zermelo", "always")
    study = Study(spec)
    mesh = solution.layout.on(solution.mesh.__class__.uniform(study.mesh.t0, study.mesh.tf, 40,
                                                               4)).pieces
    sizes = {}
    for symbolic in (cs.SX, cs.MX):
        generator = cs.CodeGenerator("replay.c")
        generator.add(_build(study.problem, mesh, 1, OpenLoop, symbolic))
        generator.generate(str(tmp_path) + "/")
        sizes[symbolic.__name__] = (tmp_path / "replay.c").stat().st_size
    assert sizes["MX"] < sizes["SX"] / 10, sizes
