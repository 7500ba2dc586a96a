"""cdoc: batch studies of co-state desensitized optimal control (C-DOC).

The public Python API is `load` and what it returns (`cdoc_cli.api`, README "Python
API"); every other module is internal. The names are imported on first use, so
`cdoc --version` does not pay for CasADi.
"""

__version__ = "0.3.0"

__all__ = ["CheckResult", "InputError", "MonteCarloResult", "Problem", "SweepResult", "load"]


def __getattr__(name: str):
    if name in __all__:
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module 'cdoc_cli' has no attribute {name!r}")
