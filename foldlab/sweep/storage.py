"""Where a study lives, and how a worker that died mid-trial is noticed.

Storage URLs (``storage:`` in the sweep file, ``--storage`` on the command line):

* nothing: ``sqlite:///<output_dir>/study.db``, a SQLite file next to the sweep's outputs (fine for the
  workers of one machine; Optuna advises a server database or a journal file for many);
* ``journal:PATH``: Optuna's ``JournalStorage`` on a ``JournalFileBackend`` (an append-only log file; works
  on a shared file system, with no server);
* any SQLAlchemy URL Optuna's ``RDBStorage`` takes: ``postgresql://user:pw@host/db``, ``mysql+pymysql://...``,
  ``sqlite:///path.db``.

Heartbeats: while a trial runs, its worker beats every ``interval`` seconds (a trial user attribute,
``foldlab:heartbeat``, so that every storage has them). A RUNNING trial with no sign of life (a beat, or its
start) for ``grace`` seconds belongs to a worker that was killed; the next worker to look fails it and queues
a copy (Optuna's ``RetryHeartbeatStaleTrialCallback``, up to ``retries`` copies), so the point runs again.
Optuna's own RDB heartbeat is not used: it ignores a RUNNING trial that has no beat yet, so a worker killed
between claiming a trial and its first beat would leave that trial RUNNING for ever. Beats compare clocks:
the machines of one study should keep their clocks in sync (NTP).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import random
import threading
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from foldlab.sweep.errors import SweepError

__all__ = [
    "HEARTBEAT_ATTR",
    "beating",
    "fail_stale_trials",
    "open_storage",
    "retry_callback",
    "shown_url",
    "trial_id_of",
]

HEARTBEAT_ATTR = "foldlab:heartbeat"
_OPEN_ATTEMPTS = 8


@contextlib.contextmanager
def _quiet_experimental() -> Iterator[None]:
    # The retry callback is "experimental" since Optuna 2.8: stable in practice, and the warning gives a
    # user nothing to act on.
    import optuna

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        yield


def retry_callback(retries: int) -> Any:
    """Optuna's callback that queues a copy of a failed trial (at most ``retries`` copies per trial)."""
    from optuna.storages import RetryHeartbeatStaleTrialCallback

    with _quiet_experimental():
        return RetryHeartbeatStaleTrialCallback(max_retry=retries)


def open_storage(url: str) -> Any:
    """An Optuna storage for ``url`` (see the module doc)."""
    import optuna

    if not isinstance(url, str) or not url:
        raise SweepError(f"storage: expected an Optuna storage URL or journal:PATH, got {url!r}")
    if url.startswith("journal:"):
        path = Path(url[len("journal:") :]).expanduser()
        if not path.name:
            raise SweepError(
                f"storage {url!r}: journal:PATH needs a file path, e.g. journal:runs/sweeps/x/journal.log"
            )
        path.parent.mkdir(parents=True, exist_ok=True)
        from optuna.storages.journal import JournalFileBackend

        return optuna.storages.JournalStorage(JournalFileBackend(str(path)))
    if "://" not in url:
        raise SweepError(
            f"storage {url!r}: not a storage URL; accepted: journal:PATH, sqlite:///PATH, postgresql://..., "
            "mysql://... (any SQLAlchemy URL Optuna's RDBStorage takes)"
        )
    engine_kwargs: dict[str, Any] = {}
    if url.startswith("sqlite:"):
        db = url.split(":///", 1)[-1]
        if db and db != ":memory:":
            Path(db).parent.mkdir(parents=True, exist_ok=True)
        # Several local workers share the file: wait for its lock instead of failing at once, and let
        # SQLAlchemy (not the sqlite3 module) begin transactions, so that they can begin IMMEDIATE (below).
        engine_kwargs = {"connect_args": {"timeout": 60, "isolation_level": None}}
    for attempt in range(_OPEN_ATTEMPTS):
        try:
            storage = optuna.storages.RDBStorage(_installed_driver(url), engine_kwargs=engine_kwargs)
            if url.startswith("sqlite:"):
                _begin_immediate(storage.engine)
            return storage
        except ImportError as exc:  # a database driver that is not installed (psycopg2, pymysql)
            raise SweepError(
                f"storage {shown_url(url)!r}: its database driver is missing ({exc}); pip install it "
                "(psycopg2-binary or psycopg for postgresql://, pymysql for mysql+pymysql://)"
            ) from exc
        except (
            Exception
        ) as exc:  # SQLAlchemy's ArgumentError / OperationalError: a malformed or unreachable URL
            # Workers that start together race to create the schema ("table studies already exists", a
            # UNIQUE failure on alembic_version); the loser finds the tables made when it tries again.
            racing = any(
                word in str(exc) for word in ("already exists", "UNIQUE constraint", "Duplicate", "locked")
            )
            if racing and attempt + 1 < _OPEN_ATTEMPTS:
                time.sleep(0.2 + random.random() * 0.5)
                continue
            raise SweepError(
                f"storage {shown_url(url)!r}: cannot open it ({type(exc).__name__}: {_one_line(exc)})"
            ) from exc
    raise AssertionError("unreachable")


def _installed_driver(url: str) -> str:
    """A bare ``postgresql://`` URL with the PostgreSQL driver that is installed.

    SQLAlchemy 2.1 reads a bare ``postgresql://`` as psycopg 3; where only psycopg2 is installed (the
    ``postgres`` extra), use it rather than fail on the missing one.
    """
    import importlib.util

    if url.startswith("postgresql://") and importlib.util.find_spec("psycopg") is None:
        if importlib.util.find_spec("psycopg2") is not None:
            return "postgresql+psycopg2://" + url[len("postgresql://") :]
    return url


def shown_url(url: str) -> str:
    """The URL as a message may show it: without its password."""
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # not a URL SQLAlchemy can parse: nothing to hide
        return url


def _one_line(exc: BaseException) -> str:
    """A database error on one line, without SQLAlchemy's "[SQL: ...]" and "(Background on this error)"."""
    text = str(exc).split("(Background on this error", 1)[0].split("[SQL:", 1)[0]
    return " ".join(text.split())


def _begin_immediate(engine: Any) -> None:
    """Make every SQLite transaction take the write lock when it begins.

    Optuna claims a queued trial by reading it WAITING and writing RUNNING in one transaction, relying on
    ``SELECT ... FOR UPDATE``, which SQLite ignores: with SQLite's default deferred transactions two workers
    both read WAITING and both "claim" the trial. ``BEGIN IMMEDIATE`` serialises the transactions instead.
    """
    from sqlalchemy import event

    @event.listens_for(engine, "connect")
    def _connect(dbapi_connection: Any, record: Any) -> None:
        # WAL: readers do not wait for the writer; NORMAL sync: one fsync per checkpoint, not per commit
        # (queueing the 1296 points of Table 2: 16 s -> 9 s on a busy 2-core machine).
        dbapi_connection.execute("PRAGMA journal_mode=WAL")
        dbapi_connection.execute("PRAGMA synchronous=NORMAL")

    @event.listens_for(engine, "begin")
    def _begin(conn: Any) -> None:
        conn.exec_driver_sql("BEGIN IMMEDIATE")

    engine.dispose()  # connections made before the listeners existed are dropped


def _beat(storage: Any, trial_id: int) -> None:
    storage.set_trial_user_attr(trial_id, HEARTBEAT_ATTR, time.time())


@contextlib.contextmanager
def beating(storage: Any, trial_id: int, interval: float) -> Iterator[None]:
    """Beat for ``trial_id`` every ``interval`` seconds while the block runs (in a daemon thread)."""
    stop = threading.Event()
    _beat(storage, trial_id)

    def loop() -> None:
        while not stop.wait(interval):
            try:
                _beat(storage, trial_id)
            except Exception:  # the trial finished between two beats, or the database hiccuped
                if stop.is_set():
                    return

    thread = threading.Thread(target=loop, name=f"foldlab-heartbeat-{trial_id}", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(timeout=interval + 5)


def _last_sign_of_life(trial: Any) -> float:
    beat = trial.user_attrs.get(HEARTBEAT_ATTR)
    start = trial.datetime_start.timestamp() if trial.datetime_start else 0.0
    # A retried trial inherits its parent's user attributes (and its old beat): the start time of this
    # attempt counts too.
    return max(float(beat) if beat is not None else 0.0, start)


def fail_stale_trials(study: Any, storage: Any, *, grace: float, retries: int = 3) -> list[int]:
    """Fail the RUNNING trials whose worker stopped beating and queue a retry of each; their numbers."""
    import optuna
    from optuna.trial import TrialState

    failed: list[int] = []
    now = dt.datetime.now().timestamp()
    retry = retry_callback(retries)
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        if now - _last_sign_of_life(t) <= grace:
            continue
        trial_id = trial_id_of(storage, study, t.number)
        try:
            if not storage.set_trial_state_values(trial_id, state=TrialState.FAIL):
                continue
        except optuna.exceptions.UpdateFinishedTrialError:
            continue  # another worker failed it first, or it just finished
        failed.append(t.number)
        retry(study, storage.get_trial(trial_id))
    return failed


def trial_id_of(storage: Any, study: Any, number: int) -> int:
    """The storage's id of trial ``number`` of ``study``."""
    study_id = storage.get_study_id_from_name(study.study_name)
    return storage.get_trial_id_from_study_id_trial_number(study_id, number)
