"""Run configurations for `cdoc batch`: several problems as one study.

```yaml
out: results/paper        # default results/; each problem writes <out>/<name>/
jobs: 2                   # Monte-Carlo workers
plots: true
overrides: {samples: 100} # alpha, segments, degree, samples, seed for every problem
problems:                 # paths relative to this file
  - file: ../problems/zermelo.yaml
  - {file: ../problems/lqr_b.yaml, alpha: [0, 1000]}
```
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError

from .._model.phases import PhasedSpec, is_phased, parse_phased, with_overrides
from .._model.spec import (
    Number,
    Overrides,
    ProblemSpec,
    error_message,
    first_error,
    load_spec,
    resolve,
    yaml_path,
)
from .._model.yamlfile import read_yaml
from .._outputs.store import ARCHIVE
from ..errors import InputError


def _path_text(value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ValueError("expected a file path")
    return value


class OverridesSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)
    alpha: list[Number] | None = Field(default=None, min_length=1)
    segments: int | None = None
    degree: int | None = None
    samples: int | None = None
    seed: int | None = None
    tolerance: Number | None = None
    refine: bool | None = None
    loop: str | None = None  # montecarlo.loop; the value is checked with the problem
    max_seconds: Number | None = None
    max_nodes: int | None = None

    def merged(self, other: OverridesSpec | None) -> Overrides:
        mine = self.model_dump(exclude_none=True)
        if other is not None:
            mine.update(other.model_dump(exclude_none=True, exclude={"file"}))
        return Overrides(**mine)


class BatchProblem(OverridesSpec):
    file: Annotated[str, BeforeValidator(_path_text)]


class BatchConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)
    out: Annotated[str, BeforeValidator(_path_text)] = "results"
    jobs: int = Field(default=1, ge=1, le=256)
    plots: bool = True
    overrides: OverridesSpec = Field(default_factory=OverridesSpec)
    problems: list[BatchProblem] = Field(min_length=1)


def load_batch(path: str | Path, extra: Overrides | None = None
               ) -> tuple[BatchConfig, list[tuple[ProblemSpec | PhasedSpec, str]]]:
    """Read a run configuration and every problem it names, resolved (a multi-phase file
    as a PhasedSpec); nothing is run."""
    path = Path(path)
    data = read_yaml(path, kind="run configuration")
    try:
        config = BatchConfig.model_validate(data)
    except ValidationError as error:
        first = first_error(error)
        raise InputError(str(path), yaml_path(first["loc"]), error_message(first, BatchConfig)) \
            from None
    specs: list[tuple[ProblemSpec | PhasedSpec, str]] = []
    names: dict[str, int] = {}
    from_command_line = set(extra.changes()) if extra is not None else set()
    for index, entry in enumerate(config.problems):
        file = (path.parent / entry.file)
        if not file.exists():
            raise InputError(str(path), f"problems[{index}].file", f"no such problem file: "
                             f"{file}")
        overrides = config.overrides.merged(entry)
        if extra is not None:
            overrides = Overrides(**{**overrides.changes(), **extra.changes()})

        def blame(key, index=index, entry=entry):
            if key in from_command_line:
                return "command line", f"--{key}"
            if getattr(entry, key) is not None:
                return str(path), f"problems[{index}].{key}"
            return str(path), f"overrides.{key}"

        data = read_yaml(file)
        if is_phased(data):  # a multi-phase problem: its overrides as phases.py takes them
            spec: Any = parse_phased(with_overrides(data, overrides.changes()), str(file))
        else:
            spec = resolve(load_spec(file), overrides, str(file), blame)
        if spec.name == ARCHIVE:
            raise InputError(str(path), f"problems[{index}].file", f"problem name "
                             f"'{spec.name}' is the batch folder's own {ARCHIVE}/ (where an "
                             "earlier batch's files go); give the problem another name")
        if spec.name in names:
            raise InputError(str(path), f"problems[{index}].file", f"problem name "
                             f"'{spec.name}' is already used by problems[{names[spec.name]}]; "
                             "their results would share a folder")
        names[spec.name] = index
        specs.append((spec, str(file)))
    return config, specs
