"""The results folder: atomic writes, a key per resolved run, a cache of solved alphas.

A folder holds the results of one resolved problem (problem file after the command-line
overrides, mesh, solver options). Its key, a hash of all that, is kept in `run.yaml`.
A run with another key never overwrites: the earlier files move to `archive/<key>/`
first, and the move is reported. Every solved alpha is cached as soon as it is solved,
so an interrupted sweep loses nothing and a re-run solves only what is missing.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

from .errors import InputError
from .transcribe import Solution

CACHE = ".cache"
ARCHIVE = "archive"
RUN_FILE = "run.yaml"


def run_key(resolved: dict) -> str:
    """A short stable hash of the resolved problem and options."""
    text = json.dumps(resolved, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def write_atomic(path: Path, writer: Callable[[Path], None]) -> None:
    """Write through a temporary file in the same folder, then rename over `path`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.",
                                         suffix=path.suffix)
    os.close(handle)
    temporary = Path(temporary)
    try:
        writer(temporary)
        os.chmod(temporary, 0o644)  # mkstemp makes 0600; results are meant to be shared
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()


def write_text(path: Path, text: str) -> None:
    write_atomic(path, lambda p: p.write_text(text, encoding="utf-8"))


def read_key(folder: Path) -> str | None:
    try:
        data = yaml.safe_load((folder / RUN_FILE).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError):
        return None
    return data.get("key") if isinstance(data, dict) else None


class ResultsFolder:
    """One run's output folder, claimed for one key.

    Output files belong to the folder key (the whole resolved run); cached solutions
    live under `.cache/<solution key>/` and survive archiving, since their key already
    says what they are the solution of.
    """

    def __init__(self, folder: Path, key: str, solution_key: str, force: bool = False):
        self.folder = Path(folder)
        self.key = key
        self.solution_key = solution_key
        self.force = force
        self.archived_to: Path | None = None

    def claim(self) -> None:
        """Make the folder ours: archive another run's outputs; on --force drop ours."""
        folder = self.folder
        if folder.exists() and not folder.is_dir():
            raise InputError("command line", "--out", f"{folder} exists and is not a folder")
        outputs = ([p for p in folder.iterdir() if p.name not in (ARCHIVE, CACHE)]
                   if folder.exists() else [])
        previous = read_key(folder) if outputs else None
        if self.force:
            shutil.rmtree(folder / CACHE / self.solution_key, ignore_errors=True)
        if outputs:
            if previous == self.key and self.force:
                self._clear(outputs)
            elif previous != self.key:
                self.archived_to = self._archive(outputs, previous or "unknown")
        (folder / CACHE / self.solution_key).mkdir(parents=True, exist_ok=True)

    def _archive(self, entries: list[Path], previous: str) -> Path:
        target = self.folder / ARCHIVE / previous
        suffix = 1
        while target.exists():
            suffix += 1
            target = self.folder / ARCHIVE / f"{previous}-{suffix}"
        target.mkdir(parents=True)
        for entry in entries:
            shutil.move(str(entry), str(target / entry.name))
        return target

    @staticmethod
    def _clear(entries: list[Path]) -> None:
        for entry in entries:
            if entry.is_dir():
                shutil.rmtree(entry)
            else:
                entry.unlink()

    def path(self, name: str) -> Path:
        return self.folder / name

    # -- cache of solutions ----------------------------------------------------------------

    def _solution_path(self, alpha: float) -> Path:
        return self.folder / CACHE / self.solution_key / f"alpha_{float(alpha)!r}.npz"

    def load_solution(self, alpha: float) -> Solution | None:
        path = self._solution_path(alpha)
        if not path.exists():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                return Solution(
                    alpha=float(data["alpha"]), status=str(data["status"]), Z=data["Z"],
                    U=data["U"], J=float(data["J"]), J_s=float(data["J_s"]),
                    sensitivity=float(data["sensitivity"]),
                    iterations=int(data["iterations"]), solve_s=float(data["solve_s"]),
                    return_status=str(data["return_status"]), message=str(data["message"]),
                    from_cache=True,
                    warm={"x": data["warm_x"], "lam_x": data["warm_lam_x"],
                          "lam_g": data["warm_lam_g"]})
        except (OSError, KeyError, ValueError):
            return None  # a damaged cache entry is recomputed

    def save_solution(self, solution: Solution) -> None:
        def writer(path: Path):
            with open(path, "wb") as handle:
                np.savez(handle, alpha=solution.alpha, status=solution.status, Z=solution.Z,
                         U=solution.U, J=solution.J, J_s=solution.J_s,
                         sensitivity=solution.sensitivity, iterations=solution.iterations,
                         solve_s=solution.solve_s, return_status=solution.return_status,
                         message=solution.message,
                         **{f"warm_{key}": np.asarray(solution.warm.get(key, np.zeros(0)),
                                                      dtype=float).ravel()
                            for key in ("x", "lam_x", "lam_g")})

        write_atomic(self._solution_path(solution.alpha), writer)
