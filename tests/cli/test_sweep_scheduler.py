"""``--scheduler``: loopback by default, another machine only with ``--allow-remote-scheduler``, and tls://.

No test reaches beyond loopback: the remote addresses meet a stand-in ``distributed.Client``
that records them, and the TLS cluster listens on 127.0.0.1 with certificates made here.
"""

import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from typing import ClassVar

import pytest
from problems import BASE, TINY

from cyclic_arm.cli.app import main
from cyclic_arm.sweep import format_csv, parse_sweep, run_sweep

distributed = pytest.importorskip("distributed")
dask = pytest.importorskip("dask")


class FakeClient:
    """Stands in for ``distributed.Client``: records each address and runs the work on local threads."""

    addresses: ClassVar[list[str]] = []

    def __init__(self, address, **kwargs):
        FakeClient.addresses.append(address)
        self.pool = ThreadPoolExecutor(2)

    def get_executor(self, **kwargs):
        return self.pool

    def close(self, timeout=None):
        self.pool.shutdown()


@pytest.fixture()
def fake_client(monkeypatch):
    FakeClient.addresses = []
    monkeypatch.setattr(distributed, "Client", FakeClient)
    return FakeClient


@pytest.fixture()
def sweep_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(TINY)
    return path


@pytest.mark.parametrize(
    "address",
    [
        "tcp://10.0.0.5:8786",
        "tcp://0.0.0.0:8786",
        "tcp://scheduler.example:8786",
        "tls://[2001:db8::1]:8786",
        "tcp://128.0.0.1:8786",
    ],
)
@pytest.mark.hostile_cli
def test_remote_scheduler_needs_the_flag(tmp_path, sweep_file, fake_client, capsys, address):
    code = main(["sweep", str(sweep_file), "--out", str(tmp_path / "o"), "--scheduler", address])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("error: --scheduler: ") and "Traceback" not in err, err
    assert "--allow-remote-scheduler" in err and "not a loopback address" in err
    assert fake_client.addresses == []  # refused before any connection
    assert not (tmp_path / "o").exists()


def test_remote_scheduler_with_the_flag_warns_in_one_line(tmp_path, sweep_file, fake_client, capsys):
    code = main(
        [
            "sweep",
            str(sweep_file),
            "--out",
            str(tmp_path / "o"),
            "--scheduler",
            "tcp://10.0.0.5:8786",
            "--allow-remote-scheduler",
        ]
    )
    err = capsys.readouterr().err
    assert code == 0, err
    warnings = [line for line in err.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "must be trusted" in warnings[0] and "tls://" in warnings[0], err
    assert fake_client.addresses == ["tcp://10.0.0.5:8786"]
    assert (tmp_path / "o" / "sweep.csv").read_text() == format_csv(run_sweep(parse_sweep(TINY)))


@pytest.mark.parametrize(
    "address", ["tcp://127.0.0.1:8786", "tcp://127.3.2.1:8786", "tcp://localhost:8786", "tcp://[::1]:8786"]
)
def test_loopback_scheduler_needs_no_flag_and_no_warning(tmp_path, sweep_file, fake_client, capsys, address):
    assert main(["sweep", str(sweep_file), "--out", str(tmp_path / "o"), "--scheduler", address]) == 0
    assert "warning:" not in capsys.readouterr().err
    assert fake_client.addresses == [address]


@pytest.mark.hostile_cli
def test_tls_without_certificates_is_refused_in_one_line(tmp_path, sweep_file, fake_client, capsys):
    with dask.config.set({"distributed.comm.tls.ca-file": None, "distributed.comm.tls.client.cert": None}):
        code = main(["sweep", str(sweep_file), "--out", str(tmp_path / "o"), "--scheduler", "tls://127.0.0.1:8786"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "distributed.comm.tls.ca-file" in err, err
    assert fake_client.addresses == []


def self_signed(folder, name):
    """A self-signed certificate and key, as Dask's ``Security.temporary()`` makes them (that needs
    ``cryptography``, not installed here: openssl makes them instead)."""
    openssl = shutil.which("openssl")
    if openssl is None:
        pytest.skip("no openssl to make a test certificate")
    cert, key = folder / f"{name}.pem", folder / f"{name}.key"
    args = "req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 1".split()
    subprocess.run(
        [openssl, *args, "-subj", f"/CN={name}", "-keyout", str(key), "-out", str(cert)],
        check=True,
        capture_output=True,
        timeout=60,
    )
    return str(cert), str(key)


def client_tls(ca, cert, key):
    """Dask's configuration of a TLS client: the CA it trusts, its certificate and key."""
    return {
        "distributed.comm.tls.ca-file": ca,
        "distributed.comm.tls.client.cert": cert,
        "distributed.comm.tls.client.key": key,
    }


@pytest.mark.dask
@pytest.mark.hostile_cli
def test_tls_scheduler_on_loopback(tmp_path, sweep_file, capsys):
    cert, key = self_signed(tmp_path, "cluster")
    roles = {f"tls_{r}_{k}": v for r in ("client", "scheduler", "worker") for k, v in (("cert", cert), ("key", key))}
    security = distributed.Security(tls_ca_file=cert, require_encryption=True, **roles)
    cluster = distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=2,
        processes=True,
        protocol="tls",
        host="127.0.0.1",
        security=security,
        dashboard_address=None,
    )
    try:
        address = cluster.scheduler_address
        assert address.startswith("tls://127.0.0.1:")
        with dask.config.set(client_tls(cert, cert, key)):
            code = main(["sweep", str(sweep_file), "--out", str(tmp_path / "o"), "--scheduler", address])
        err = capsys.readouterr().err
        assert code == 0, err
        assert "warning:" not in err
        assert (tmp_path / "o" / "sweep.csv").read_text() == format_csv(run_sweep(parse_sweep(TINY)))
        # a client whose certificate the cluster's CA did not sign is turned away, in one line
        with dask.config.set(client_tls(cert, *self_signed(tmp_path, "stranger"))):
            code = main(["sweep", str(sweep_file), "--out", str(tmp_path / "s"), "--scheduler", address])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and "cannot connect to the Dask scheduler" in err, err
    finally:
        cluster.close()


@pytest.mark.parametrize("command", ["bases", "region"])
@pytest.mark.hostile_cli
def test_bases_and_region_share_the_remote_rule(tmp_path, fake_client, capsys, command):
    scenario = tmp_path / "s.toml"
    scenario.write_text(BASE)
    args = [command, str(scenario), "--scheduler", "tcp://10.0.0.5:8786"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--allow-remote-scheduler" in err and fake_client.addresses == []
    main([*args, "--allow-remote-scheduler", *(["--levels", "1", "--samples", "1", "--cycles", "2"]
                                                if command == "region" else ["--bases", "poly3"])])
    warnings = [line for line in capsys.readouterr().err.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "must be trusted" in warnings[0]
    assert fake_client.addresses == ["tcp://10.0.0.5:8786"]
