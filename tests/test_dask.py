"""The distributed engine: a local dask.distributed cluster on loopback gives the same
Monte-Carlo files as the local run with the same seed."""

import pytest
from conftest import PROBLEMS

distributed = pytest.importorskip("distributed")  # the cdoc-cli[dask] extra, in [test]


@pytest.fixture(scope="module")
def scheduler():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        yield cluster.scheduler_address


def test_dask_backend_matches_local_run(cli, tmp_path, scheduler):
    args = ["montecarlo", PROBLEMS / "zermelo.yaml", "--alpha", "0,100,10000", "--samples",
            "300", "--seed", "5", "--no-plots"]
    code, _, err = cli(*args, "--out", tmp_path / "local")
    assert code == 0, err
    code, _, err = cli(*args, "--out", tmp_path / "dask", "--backend", "dask", "--scheduler",
                       scheduler)
    assert code == 0, err
    for name in ["montecarlo.csv", "montecarlo_summary.csv", "trajectory.csv"]:
        assert (tmp_path / "local" / name).read_bytes() == (tmp_path / "dask" / name).read_bytes()


def test_dask_backend_needs_a_scheduler(cli, tmp_path):
    code, _, err = cli("montecarlo", PROBLEMS / "zermelo.yaml", "--backend", "dask", "--out",
                       tmp_path / "o")
    assert code == 2 and "--scheduler" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
