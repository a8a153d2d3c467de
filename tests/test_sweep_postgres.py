"""foldlab sweep past one machine: workers on a real PostgreSQL server, and database URLs that do not work.

The fixture starts a throw-away PostgreSQL (Debian's package, ``/usr/lib/postgresql/<v>/bin``, or ``initdb``
on the PATH) in a temporary folder, listening on a unix socket only, as the ``postgres`` user when the tests
run as root (``initdb`` and ``postgres`` refuse root). Where no server can be found or started, the
PostgreSQL test is skipped and says why.
"""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import optuna
import pytest
from optuna.trial import TrialState
from test_sweep import _params_of, _tiny_training_sweep, _worker, _write

from foldlab.sweep.storage import open_storage

SERVER_USER = "postgres"
LRS = [1e-3, 1e-2]


def _pg_bin() -> Path | None:
    """The folder of initdb/pg_ctl: the newest Debian PostgreSQL, else the PATH's."""
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"), key=lambda p: int(p.split("/")[4]))
    if found:
        return Path(found[-1]).parent
    initdb = shutil.which("initdb")
    return Path(initdb).parent if initdb else None


def _as_server_user(cmd: list[str]) -> list[str]:
    if os.geteuid() != 0:
        return cmd
    runuser = shutil.which("runuser")
    if runuser is None:
        pytest.skip("PostgreSQL refuses to run as root and runuser is missing to run it as another user")
    return [runuser, "-u", SERVER_USER, "--", *cmd]


@pytest.fixture(scope="module")
def postgres_url() -> Iterator[str]:
    """``postgresql://`` URL of a fresh server (trust auth, superuser ``foldlab``, unix socket only)."""
    pytest.importorskip(
        "psycopg2", reason="the PostgreSQL driver psycopg2 is not installed (pip install .[test])"
    )
    bin_dir = _pg_bin()
    if bin_dir is None:
        pytest.skip("PostgreSQL not found (no /usr/lib/postgresql/*/bin/initdb, no initdb on the PATH)")
    if os.geteuid() == 0:
        try:
            pwd.getpwnam(SERVER_USER)
        except KeyError:
            pytest.skip(f"running as root and there is no {SERVER_USER!r} user to run PostgreSQL as")
    # A short path: a unix socket's path must stay under ~100 characters.
    root = Path(tempfile.mkdtemp(prefix="foldlab-pg-"))
    if os.geteuid() == 0:
        shutil.chown(root, user=SERVER_USER)
    data, log = root / "data", root / "server.log"
    options = f"-k {root} -c listen_addresses='' -p 5432 -c fsync=off -c full_page_writes=off"
    try:
        init = subprocess.run(
            _as_server_user(
                [
                    str(bin_dir / "initdb"),
                    "-D",
                    str(data),
                    "-U",
                    "foldlab",
                    "--auth=trust",
                    "-E",
                    "UTF8",
                    "--no-sync",
                ]
            ),
            capture_output=True,
            text=True,
            timeout=120,
        )
        if init.returncode != 0:
            pytest.skip(f"initdb failed ({bin_dir}): {(init.stderr or init.stdout).strip()[-500:]}")
        start = subprocess.run(
            _as_server_user(
                [
                    str(bin_dir / "pg_ctl"),
                    "-D",
                    str(data),
                    "-l",
                    str(log),
                    "-w",
                    "-t",
                    "60",
                    "-o",
                    options,
                    "start",
                ]
            ),
            capture_output=True,
            text=True,
            timeout=120,
        )
        if start.returncode != 0:
            tail = log.read_text()[-500:] if log.exists() else start.stderr
            pytest.skip(f"PostgreSQL did not start ({bin_dir}): {tail.strip()}")
        yield f"postgresql+psycopg2://foldlab@/postgres?host={root}"
    finally:
        if data.is_dir():
            subprocess.run(
                _as_server_user([str(bin_dir / "pg_ctl"), "-D", str(data), "-m", "immediate", "stop"]),
                capture_output=True,
                timeout=60,
            )
        shutil.rmtree(root, ignore_errors=True)


def _wait_for(predicate, timeout: float, what: str, procs=()) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline or any(p.poll() is not None for p in procs):
            raise AssertionError(f"gave up waiting for {what}")
        time.sleep(0.05)


@pytest.mark.slow
def test_two_workers_on_postgresql_one_killed_mid_trial(tmp_path, tiny_dataset, postgres_url):
    # Two grid points, one per worker: three trials in all with the retry of the killed one.
    sweep = _tiny_training_sweep(tmp_path, tiny_dataset, storage=postgres_url, space={"model.lr": LRS})
    logs = [tmp_path / "w0.log", tmp_path / "w1.log", tmp_path / "w0-again.log"]
    victim = _worker(sweep, tmp_path, log=logs[0])
    other = _worker(sweep, tmp_path, log=logs[1])
    procs = [victim, other]
    try:
        # Mid-trial: the victim has claimed a grid point and is building or training it.
        _wait_for(
            lambda: "trial " in logs[0].read_text() and ": {" in logs[0].read_text(),
            180,
            "the first worker to start a trial",
            [victim],
        )
        victim.send_signal(signal.SIGKILL)
        assert victim.wait(timeout=30) == -signal.SIGKILL
        started = [line for line in logs[0].read_text().splitlines() if ": {" in line]
        killed_number = int(started[-1].split("trial ")[1].split(":")[0])
        again = _worker(sweep, tmp_path, log=logs[2])
        procs.append(again)
        for proc, log in ((other, logs[1]), (again, logs[2])):
            assert proc.wait(timeout=240) == 0, log.read_text()[-3000:]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    trials = optuna.load_study(study_name="tiny", storage=open_storage(postgres_url)).get_trials()
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    seen = [(t.number, t.state, t.params) for t in trials]
    assert _params_of(complete) == [(("model.lr", lr),) for lr in LRS], seen  # each point once
    killed = trials[killed_number]
    assert killed.state == TrialState.FAIL
    retry = [t for t in complete if t.system_attrs.get("failed_trial") == killed_number]
    assert len(retry) == 1 and retry[0].params == killed.params
    assert not [t for t in trials if t.state in (TrialState.RUNNING, TrialState.WAITING)]
    results = (tmp_path / "out" / "results.md").read_text()
    assert "2 complete, 1 fail (of 2)" in results and "postgresql+psycopg2://foldlab@/postgres" in results


def test_unreachable_database_is_a_one_line_error_naming_it(tmp_path, capsys):
    from foldlab.cli import main

    sweep = _write(
        tmp_path / "s.yaml",
        {
            "base": str(Path(__file__).parents[1] / "configs" / "quickstart.yaml"),
            "space": {"model.lr": [0.1]},
            "output_dir": str(tmp_path / "out"),
        },
    )
    url = "postgresql://foldlab:s3cret@127.0.0.1:1/foldlab"  # port 1: nothing listens there
    assert main(["sweep", "--config", str(sweep), "--storage", url]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "storage 'postgresql://foldlab:***@127.0.0.1:1/foldlab': cannot open it" in err, err
    assert "s3cret" not in err
    assert not (tmp_path / "out" / "results.md").exists()
