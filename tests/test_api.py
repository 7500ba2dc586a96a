"""The public Python API (issue 14): the examples of docs/python-api.md run as written,
and their numbers are the command line's."""

import re

import pandas as pd
import pytest
from conftest import ROOT


def readme_example(which: int = 0) -> str:
    """The `which`-th Python example of the API's page (linked from the README)."""
    text = (ROOT / "docs" / "python-api.md").read_text()
    return re.findall(r"```python\n(.*?)```", text, re.S)[which]


def test_the_readme_example_runs_as_written(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    example = readme_example().replace('"zermelo-figures"', repr(str(tmp_path / "figs")))
    namespace = {}
    exec(compile(example, "python-api.md", "exec"), namespace)  # noqa: S102 - our own docs
    sweep, spread = namespace["sweep"], namespace["spread"]
    assert list(sweep.table["status"]) == ["solved"] * 3
    assert sweep.table["J"].iloc[0] == pytest.approx(-2.7807536, abs=1e-6)
    summary = spread.summary
    assert (summary["J_std"] - summary["J_std_linear"]).abs().max() < 1e-6
    assert {p.name for p in (tmp_path / "figs").glob("*.png")} >= {"summary.png",
                                                                 "montecarlo.png"}
    assert "lambda_x2' = -p*lambda_x1" in capsys.readouterr().out
    # labelled values (issue 26): by name, equal to the tables' columns
    best = namespace["best"]
    row = sweep.table[sweep.table["alpha"] == 100].iloc[0]
    assert best.mu0["p"] == row["mu0_p"] and best.J == row["J"]
    assert list(best.mu0.index) == ["p"] and list(best.x_final.index) == ["x1", "x2"]
    assert best.x_final["x2"] == pytest.approx(0.0, abs=1e-9)  # back on the shore
    assert best.control(0.3).shape == () and best.control([[0.1, 0.2]]).shape == (1, 2)
    assert list(best.trajectory.columns[:4]) == ["t", "x1", "x2", "u"]
    problem = namespace["problem"]
    assert problem.nominal["p"] == 10.0 and problem.solve(100).J == pytest.approx(best.J)
    for result in (best, sweep, spread, problem):
        text = repr(result)
        assert len(text) < 200 and "array(" not in text, text
    assert "<table>" in best._repr_html_()
    with pytest.raises(namespace["cdoc"].InputError, match="argument: solve: alpha"):
        problem.solve(-1)


@pytest.mark.slow
def test_the_readme_commands_example_runs_as_written(tmp_path, monkeypatch):
    """The second example: every command through the API, in a fresh folder."""
    monkeypatch.chdir(tmp_path)
    for folder in ("problems", "configs"):
        (tmp_path / folder).symlink_to(ROOT / folder)
    first = readme_example(0).splitlines()
    setup = "\n".join(line for line in first if "cdoc.load(" in line or "import" in line)
    example = readme_example(1).replace('"baseline/smoke"', '"results/smoke"')
    namespace = {}
    exec(compile(setup + "\n" + example, "python-api.md", "exec"), namespace)  # noqa: S102
    run, check, runs = namespace["run"], namespace["check"], namespace["runs"]
    assert check.passed and not run.failed
    assert (tmp_path / "results" / "zermelo" / "check.csv").exists()
    assert (tmp_path / "results" / "zermelo" / "montecarlo_summary.csv").exists()
    assert [r.problem.name for r in runs] == ["zermelo", "lqr_b"]
    assert (tmp_path / "results" / "smoke" / "report.md").exists()
    assert namespace["moved"] == []


def test_the_api_gives_the_command_lines_numbers(cli, tmp_path):
    import cdoc_cli as cdoc

    problem = cdoc.load(ROOT / "problems" / "lqr_b.yaml", segments=10, alpha=[0, 1000])
    ours = problem.montecarlo(samples=30, seed=2)
    code, _, err = cli("montecarlo", ROOT / "problems" / "lqr_b.yaml", "--segments", "10",
                       "--alpha", "0,1000", "--samples", "30", "--seed", "2", "--out",
                       tmp_path / "o", "--no-plots")
    assert code == 0, err
    theirs = pd.read_csv(tmp_path / "o" / "montecarlo_summary.csv")
    assert ours.summary["J_std"].to_numpy() == pytest.approx(theirs["J_std"].to_numpy(),
                                                              rel=1e-12)
    sweep = pd.read_csv(tmp_path / "o" / "sweep.csv")
    assert ours.sweep.table["mu0_b"].to_numpy() == pytest.approx(sweep["mu0_b"].to_numpy(),
                                                                 rel=1e-12)


def test_a_dict_problem_and_bad_input():
    import yaml

    import cdoc_cli as cdoc
    from cdoc_cli._model.yamlfile import read_yaml

    data = read_yaml(ROOT / "problems" / "zermelo.yaml")
    problem = cdoc.load(data, segments=10, alpha=[0])
    assert problem.solve().solved
    data["states"]["x1"]["intial"] = 0.0
    with pytest.raises(cdoc.InputError, match=r"states\.x1\.intial: unknown key"):
        cdoc.load(data)
    assert yaml  # the dict is what a YAML file gives


def test_only_the_api_is_public():
    import cdoc_cli

    assert {"load", "Problem", "SweepResult", "MonteCarloResult", "CheckResult", "InputError",
            "Run", "load_batch", "run_batch", "diff", "schema"} <= set(cdoc_cli.__all__)
    with pytest.raises(AttributeError):
        cdoc_cli.Study  # noqa: B018 - internal


def _imports(path):
    """(module, name) of every import in a file, relative ones as '.module'."""
    import ast

    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            module = "." * node.level + (node.module or "")
            found += [(module, alias.name) for alias in node.names]
        elif isinstance(node, ast.Import):
            found += [(alias.name, None) for alias in node.names]
    return found


def test_the_command_line_and_the_benchmarks_use_only_the_api():
    import cdoc_cli

    cli = {module for module, _ in _imports(ROOT / "cdoc_cli" / "cli.py")
           if module.startswith(".")}
    # .errors is the API's exception (cdoc_cli.InputError) and its one-line text; .progress
    # the API's Reporter (cdoc_cli.Reporter), which the command line's reporter extends
    # (through .api it would load CasADi for `cdoc --version`); .lifetime makes SIGTERM
    # stop the command as Ctrl-C does
    assert cli <= {".", ".api", ".errors", ".progress", ".lifetime"}, cli
    assert {name for module, name in _imports(ROOT / "cdoc_cli" / "cli.py")
            if module == ".api"} <= set(cdoc_cli.__all__)
    for script in ("run.py", "published.py"):
        used = [(m, n) for m, n in _imports(ROOT / "benchmarks" / script)
                if m.startswith("cdoc_cli")]
        assert used and all(m == "cdoc_cli" for m, _ in used), (script, used)


def test_the_api_names_are_the_packages():
    import cdoc_cli
    from cdoc_cli import api

    assert set(cdoc_cli.__all__) == set(api.__all__)
    for name in api.__all__:
        assert getattr(cdoc_cli, name) is getattr(api, name)


def test_a_problem_with_other_alphas_and_on_another_mesh():
    import cdoc_cli as cdoc

    problem = cdoc.load(ROOT / "problems" / "zermelo.yaml", segments=10)
    one = problem.only([100.0])
    assert one.alphas == [100.0] and problem.alphas != [100.0]
    for wrong in ([-1.0], [], [float("nan")]):
        with pytest.raises(cdoc.InputError, match="argument: only: alphas: give at least"):
            problem.only(wrong)  # the argument is named, not a file key (issue 26)
    with pytest.raises(cdoc.InputError, match="argument: sweep: alphas"):
        problem.sweep([float("inf")])
    solved = one.solve().solution
    again = one.on_mesh(solved.mesh).solve().solution
    assert again.mesh == solved.mesh
    assert again.J == pytest.approx(solved.J, abs=1e-9)
    # one IPOPT solve on the file's mesh: no refinement, IPOPT's status
    nlp = one.solve_nlp(100.0)
    assert nlp.mesh == one.mesh and nlp.J == pytest.approx(solved.J, rel=1e-6)
    assert 0 < nlp.functions_s < nlp.solve_s  # IPOPT's time in the NLP's functions
    assert problem.parameters == ["p"] and problem.has_costates and not problem.free_time


def test_a_cold_sweep_finds_the_warm_sweeps_optima():
    import cdoc_cli as cdoc

    problem = cdoc.load(ROOT / "problems" / "zermelo.yaml", segments=10)
    warm, cold = problem.sweep([0, 100, 1e4]), problem.sweep([0, 100, 1e4], warm=False)
    assert cold.solved and warm.solved
    # the same optima to the solves' tolerance, not the same iterates
    assert cold.table["J"].to_numpy() == pytest.approx(warm.table["J"].to_numpy(), rel=1e-7)
    assert cold.table["iterations"].sum() > warm.table["iterations"].sum()


def test_a_run_writes_the_command_lines_folder_and_diff_sees_a_change(tmp_path):
    import cdoc_cli as cdoc

    problem = cdoc.load(ROOT / "problems" / "lqr_b.yaml", segments=10, alpha=[0, 1000],
                        samples=20)
    notes = []

    class Notes(cdoc.Reporter):
        def note(self, message):
            notes.append(message)

    run = problem.run(tmp_path / "a", montecarlo=True, plots=False, progress=Notes())
    assert {p.name for p in run.written} == {"sweep.csv", "trajectory.csv", "montecarlo.csv",
                                             "montecarlo_summary.csv", "run.yaml"}
    assert run.folder == tmp_path / "a" and not run.failed
    assert list(run.summary["alpha"]) == [0.0, 1000.0]
    again = problem.run(tmp_path / "a", montecarlo=True, plots=False, progress=Notes())
    assert all(s.from_cache for s in again.solutions)
    assert any("reused 2 cached alpha" in n for n in notes)
    assert cdoc.diff(tmp_path / "a", tmp_path / "a").moved == []
    with pytest.raises(TypeError, match="unknown run options: plot "):
        problem.run(tmp_path / "b", plot=False)
    assert cdoc.methods() == ["costate", "sensitivity-matrix", "sensitivity-function",
                              "feedback"]
    # lqr_b has no feedback block, so the feedback method does not take it
    assert cdoc.methods(problem) == ["costate", "sensitivity-matrix", "sensitivity-function"]


def test_check_refuses_a_method_without_costates(cli, tmp_path):
    import cdoc_cli as cdoc
    from cdoc_cli._model.yamlfile import read_yaml

    data = read_yaml(ROOT / "problems" / "lqr_b.yaml")
    data["desensitize"]["method"] = "sensitivity-matrix"
    problem = cdoc.load(data, segments=10, alpha=[0])
    with pytest.raises(cdoc.InputError, match="desensitize.method: cdoc check verifies "
                       "co-states; method sensitivity-matrix carries none"):
        problem.check()
    file = tmp_path / "matrix.yaml"
    file.write_text(__import__("yaml").safe_dump(data))
    code, _, err = cli("check", file, "--out", tmp_path / "o")
    assert code == 2 and "carries none" in err and not (tmp_path / "o").exists()


def test_the_control_law_example_runs_as_written(tmp_path, monkeypatch):
    """The third example: a law of one's own, after the first example's sweep."""
    monkeypatch.chdir(ROOT)
    setup = readme_example(0).replace('"zermelo-figures"', repr(str(tmp_path / "figs")))
    namespace = {}
    exec(compile(setup + "\n" + readme_example(2), "python-api.md", "exec"), namespace)  # noqa: S102
    biased, spread = namespace["biased"], namespace["spread"]
    assert biased.table["J"].notna().all()
    assert biased.summary["J_mean"].iloc[0] != pytest.approx(spread.summary["J_mean"].iloc[0])
