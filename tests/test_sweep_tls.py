"""A study on a dask cluster over TLS (``--scheduler tls://`` with --tls-ca-file, --tls-cert,
--tls-key), the refusals around it, and the warning for a ``tcp://`` scheduler that other
machines can reach (cosim/sweeps/security.py).

The cluster is a LocalCluster with protocol tls and certificates made in the test
(distributed.security.Security.temporary, which needs the ``cryptography`` package: one
self-signed certificate that is the CA and every role's certificate).  Numbers: the TLS
cluster's rows equal the in-process run's exactly (the same code on a Master reset to the
same state, as tests/test_sweep.py holds for the other engines).
"""
from __future__ import annotations

import logging
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from cosim import sweep, sweeps
from cosim.engine.checks import UsageError
from cosim.sweeps import driver
from cosim.sweeps.security import exposure_warning, is_loopback, scheduler_security

pytest.importorskip("cryptography")
from distributed import LocalCluster  # noqa: E402
from distributed.security import Security  # noqa: E402

# 2 cases of 0.3 s: enough to prove that the cases ran on the cluster and came back
SPEC = """
scenario = "paper-circle"
controllers = ["asmc", "dosm"]
stop_time = 0.3
"""
COMPARED = ("case", "controller", "status", "steps", "max_ex_after_2s_m", "peak_torque_Nm", "torque_tv_per_s")


def _pem_files(sec: Security, folder: Path, tag: str):
    """(ca, cert, key) files of a Security.temporary(): its certificate is its own CA."""
    folder.mkdir(parents=True, exist_ok=True)
    ca, cert, key = folder / f"{tag}-ca.pem", folder / f"{tag}-cert.pem", folder / f"{tag}-key.pem"
    ca.write_text(sec.tls_ca_file)
    cert.write_text(sec.tls_client_cert)
    key.write_text(sec.tls_client_key)
    return ca, cert, key


@pytest.fixture(scope="module")
def tls_cluster(tmp_path_factory):
    """(scheduler address, (ca, cert, key) files) of a 1-worker LocalCluster that speaks TLS only."""
    sec = Security.temporary()
    files = _pem_files(sec, tmp_path_factory.mktemp("pki"), "cluster")
    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, protocol="tls",
                           host="127.0.0.1", security=sec, dashboard_address=None,
                           worker_dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                           silence_logs=logging.CRITICAL)
    try:
        assert cluster.scheduler_address.startswith("tls://")
        yield cluster.scheduler_address, files
    finally:
        cluster.close()


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    p = tmp_path_factory.mktemp("spec") / "two.toml"
    p.write_text(SPEC)
    return p


def _rows(out: Path):
    return {r["case"]: r for r in pq.read_table(out / "results.parquet").to_pylist()}


@pytest.mark.slow
def test_a_study_runs_on_a_tls_cluster_with_the_certificate_options(tls_cluster, spec, fmu_dir, tmp_path,
                                                                     capsys):
    address, (ca, cert, key) = tls_cluster
    out = tmp_path / "tls"
    code = sweep.main(["--spec", str(spec), "--out", str(out), "--scheduler", address, "--tls-ca-file", str(ca),
                        "--tls-cert", str(cert), "--tls-key", str(key), "--no-progress",
                        "--fmu-dir", str(fmu_dir)])
    err = capsys.readouterr().err
    assert code == 0, err
    assert f"dask scheduler {address} (1 worker(s))" in err
    assert "warning" not in err                    # TLS on loopback: nothing to warn about
    ref = tmp_path / "inproc"
    assert sweep.main(["--spec", str(spec), "--out", str(ref), "--workers", "1", "--no-progress",
                        "--fmu-dir", str(fmu_dir)]) == 0
    got, want = _rows(out), _rows(ref)
    assert sorted(got) == [0, 1]
    for c in want:
        assert got[c]["status"] == "ok" and got[c]["steps"] == 300
        for k in COMPARED:
            assert got[c][k] == want[c][k], (c, k)
    assert all(int(r["worker"].rsplit(":", 1)[1]) != __import__("os").getpid() for r in got.values())


@pytest.mark.slow
def test_a_tls_cluster_refuses_a_client_without_its_certificates(tls_cluster, spec, fmu_dir, tmp_path, capsys):
    address, (ca, _, _) = tls_cluster
    # a certificate that the cluster's CA did not sign (another self-signed one)
    _, other_cert, other_key = _pem_files(Security.temporary(), tmp_path / "pki", "stranger")
    for extra in (["--tls-ca-file", str(ca), "--tls-cert", str(other_cert), "--tls-key", str(other_key)],
                  []):      # none: dask's configuration, which holds no certificate here
        out = tmp_path / f"refused{len(extra)}"
        code = sweep.main(["--spec", str(spec), "--out", str(out), "--scheduler", address, *extra,
                            "--no-progress", "--fmu-dir", str(fmu_dir)])
        err = capsys.readouterr().err
        assert code == 2, err
        assert f"--scheduler {address}: cannot connect" in err and "--tls-ca-file" in err, err
        assert "Traceback" not in err and not out.exists()
    # the same port over plain tcp:// is no way in either
    plain = "tcp://" + address.split("://", 1)[1]
    code = sweep.main(["--spec", str(spec), "--out", str(tmp_path / "plain"), "--scheduler", plain,
                        "--no-progress", "--fmu-dir", str(fmu_dir)])
    err = capsys.readouterr().err
    assert code == 2 and "cannot connect" in err, err


@pytest.mark.parametrize("address, warned", [
    ("tcp://10.1.2.3:8786", True),
    ("10.1.2.3:8786", True),                 # dask's default scheme is tcp
    ("ws://192.0.2.7:8786", True),
    ("tcp://[2001:db8::1]:8786", True),
    ("tcp://127.0.0.1:8786", False),
    ("tcp://127.3.4.5:8786", False),
    ("tcp://[::1]:8786", False),
    ("tcp://localhost:8786", False),
    ("tls://10.1.2.3:8786", False),          # authenticated and encrypted
])
def test_a_tcp_scheduler_that_is_not_loopback_is_warned_about(address, warned):
    msg = exposure_warning(address)
    assert (msg is not None) == warned
    if warned:
        assert address in msg and "anyone who can reach that port can run any code on every worker" in msg
        assert "tls://" in msg and "SSH tunnel" in msg


def test_an_unresolvable_host_counts_as_exposed():
    assert not is_loopback("no-such-host.invalid")
    assert exposure_warning("tcp://no-such-host.invalid:8786") is not None


def _no_fmus(fmu_dir, controllers):
    """driver.study_fmus for tests that stop before any FMU is needed."""
    return {k: {"path": f"/nonexistent/{k}.fmu", "digest": "0" * 16} for k in ("plant", *controllers)}


def test_the_warning_comes_before_the_connection(tmp_path, spec, monkeypatch, capsys):
    seen = []

    def refuse(address, security=None, **kw):
        seen.append((address, security))
        raise UsageError(f"--scheduler {address}: cannot connect (test)")

    from cosim.sweeps import cluster
    monkeypatch.setattr(cluster, "connect", refuse)
    monkeypatch.setattr(driver, "study_fmus", _no_fmus)
    code = sweep.main(["--spec", str(spec), "--out", str(tmp_path / "o"), "--scheduler", "tcp://10.9.8.7:8786",
                        "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and seen == [("tcp://10.9.8.7:8786", None)]
    assert err.index("warning: --scheduler tcp://10.9.8.7:8786") < err.index("cannot connect")


@pytest.mark.parametrize("args, message", [
    (["--tls-ca-file", "CA"], "secure a connection to --scheduler tls://"),
    (["--scheduler", "tcp://127.0.0.1:1", "--tls-ca-file", "CA"], "need a tls:// scheduler address"),
    (["--scheduler", "tls://127.0.0.1:1", "--tls-key", "KEY"], "give --tls-cert too"),
    (["--scheduler", "tls://127.0.0.1:1", "--tls-cert", "CERT", "--tls-key", "KEY"], "--tls-ca-file is needed"),
    (["--scheduler", "tls://127.0.0.1:1", "--tls-ca-file", "MISSING"], "--tls-ca-file MISSING: no such file"),
    (["--scheduler", "tls://127.0.0.1:1", "--tls-ca-file", "NOTPEM"], "is not a PEM file"),
    (["--scheduler", "tls://host-without-port", "--tls-ca-file", "CA"], "is not a dask address"),
])
def test_bad_tls_options_exit_2_before_anything_runs(tmp_path, spec, monkeypatch, capsys, args, message):
    monkeypatch.setattr(driver, "study_fmus", _no_fmus)
    (tmp_path / "CA").write_text("-----BEGIN CERTIFICATE-----\n")
    (tmp_path / "KEY").write_text("-----BEGIN PRIVATE KEY-----\n")
    (tmp_path / "CERT").write_text("-----BEGIN CERTIFICATE-----\n")
    (tmp_path / "NOTPEM").write_text("hello\n")
    args = [str(tmp_path / a) if a in ("CA", "KEY", "CERT", "MISSING", "NOTPEM") else a for a in args]
    message = message.replace("MISSING", str(tmp_path / "MISSING"))
    out = tmp_path / "o"
    code = sweep.main(["--spec", str(spec), "--out", str(out), *args, "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and message in err, err
    assert err.count("error:") == 1 and not out.exists()


def test_security_from_files_requires_encryption(tmp_path):
    sec = Security.temporary()
    ca, cert, key = _pem_files(sec, tmp_path, "t")
    got = scheduler_security("tls://127.0.0.1:8786", ca, cert, key)
    assert got.require_encryption and got.tls_ca_file == str(ca) and got.tls_client_key == str(key)
    assert scheduler_security("tls://127.0.0.1:8786", None, None, None) is None   # dask's config decides
