"""cdoc: batch studies of co-state desensitized optimal control (C-DOC).

The public Python API is `load`, `load_batch` and what they return, with `run_batch`,
`diff` and `schema` (`cdoc_cli.api`, docs/python-api.md); the command line and the
benchmarks use nothing else. Every other module is internal. The names are imported on
first use, so `cdoc --version` does not pay for CasADi.
"""

from ._version import __version__ as __version__  # re-exported

__all__ = ["RUN_OPTIONS", "Batch", "CheckResult", "ClosedLoopResult", "Comparison",
           "ControlLaw", "Diff", "Frontier", "InputError", "MonteCarloResult", "OpenLoop",
           "PhasedProblem", "Problem", "Reporter", "Run", "Solved", "SweepResult", "diff", "load",
           "load_batch", "methods", "reach_scheduler", "run_batch", "schema"]


def __getattr__(name: str):
    if name in __all__:
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module 'cdoc_cli' has no attribute {name!r}")
