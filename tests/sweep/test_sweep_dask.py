"""The sweep on a real Dask LocalCluster (2 workers, loopback) equals the serial run."""

import pytest
from problems import TINY

from cyclic_arm.cli.app import main
from cyclic_arm.sweep import format_csv, parse_sweep, run_sweep

distributed = pytest.importorskip("distributed")

pytestmark = pytest.mark.dask


@pytest.fixture(scope="module")
def cluster():
    cl = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None)
    try:
        yield cl
    finally:
        cl.close()


def test_dask_executor_equals_serial(cluster):
    spec = parse_sweep(TINY)
    serial = run_sweep(spec)
    with distributed.Client(cluster) as client:
        rows = run_sweep(spec, executor=client.get_executor(pure=False))
        workers = client.run(lambda: "ok")
    assert len(workers) == 2
    assert format_csv(rows) == format_csv(serial)


def test_cli_scheduler_option(cluster, tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(TINY)
    assert main(["sweep", str(f), "--out", str(tmp_path), "--scheduler", cluster.scheduler_address]) == 0
    assert (tmp_path / "sweep.csv").read_text() == format_csv(run_sweep(parse_sweep(TINY)))
