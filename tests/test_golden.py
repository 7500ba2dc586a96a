"""The smoke batch against golden copies of its tables: every number to 1e-12 (relative,
and absolute below 1), timing columns aside. The copies were made before the redesign of
the numerical core (explicit problem, mesh and control signal), which left them
unchanged, and made again when mesh refinement came (the smoke meshes are coarse on
purpose, so refinement moved Zermelo's J by 1.5e-7 and lqr_b's by 2e-4 at alpha = 1000,
toward the converged values).

When a change is meant to move numbers, regenerate the copies and review the diff:
`cdoc batch configs/smoke.yaml --out /tmp/smoke`, then copy its CSV files (not archive/)
over tests/golden/smoke/."""

import csv
import math
from pathlib import Path

import pytest
from conftest import ROOT

GOLDEN = Path(__file__).parent / "golden" / "smoke"
TABLES = sorted(p.relative_to(GOLDEN) for p in GOLDEN.rglob("*.csv"))
TIMING = {"solve_s"}  # iterations are not timing: they are deterministic
RTOL = 1e-12


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    import subprocess
    import sys

    out = tmp_path_factory.mktemp("golden") / "smoke"
    subprocess.run([sys.executable, "-m", "cdoc_cli", "batch", str(ROOT / "configs" /
                    "smoke.yaml"), "--out", str(out)], check=True, capture_output=True)
    return out


def _same(a: str, b: str) -> bool:
    if a == b:
        return True
    try:
        x, y = float(a), float(b)
    except ValueError:
        return False
    if math.isnan(x) and math.isnan(y):
        return True
    return abs(x - y) <= RTOL * max(1.0, abs(x), abs(y))


def test_there_are_golden_tables():
    assert len(TABLES) == 9


@pytest.mark.parametrize("table", TABLES, ids=str)
def test_smoke_batch_matches_its_golden_tables(smoke, table):
    with open(GOLDEN / table) as handle:
        golden = list(csv.reader(handle))
    with open(smoke / table) as handle:
        fresh = list(csv.reader(handle))
    assert fresh[0] == golden[0], "columns changed"
    assert len(fresh) == len(golden), "rows changed"
    keep = [i for i, column in enumerate(golden[0]) if column not in TIMING]
    for number, (old, new) in enumerate(zip(golden[1:], fresh[1:]), start=1):
        moved = [(golden[0][i], old[i], new[i]) for i in keep if not _same(old[i], new[i])]
        assert not moved, f"{table} row {number}: {moved[:3]}"
