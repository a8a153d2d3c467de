"""foldlab sweep: sweep files, the worker loop (claims, heartbeats, retries), results, real training trials.

The end-to-end tests run real ``foldlab sweep`` processes that train real TCNs (LightningCLI through
``foldlab.train.build_cli``) on the tiny mp4 dataset, one or two optimiser steps per trial.
"""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import optuna
import pytest
import yaml
from optuna.trial import TrialState

from foldlab.sweep import SweepError, load_sweep, open_study, parse_space, parse_sweep, run_sweep
from foldlab.sweep.configs import apply_overrides, best_config, trial_config
from foldlab.sweep.metric import default_direction, progress_value
from foldlab.sweep.storage import beating, fail_stale_trials, open_storage, trial_id_of
from foldlab.sweep.worker import _claim

REPO = Path(__file__).resolve().parents[1]
QUICKSTART = REPO / "configs" / "quickstart.yaml"

optuna.logging.set_verbosity(optuna.logging.WARNING)


def _quiet(msg: str) -> None:
    pass


def _write(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _spec(tmp_path: Path, space: dict, **extra) -> dict:
    return {
        "base": str(QUICKSTART),
        "space": space,
        "storage": f"journal:{tmp_path / 'journal.log'}",
        "output_dir": str(tmp_path / "out"),
        "logger": "none",
        **extra,
    }


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.update(
        OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", WANDB_MODE="offline", FOLDLAB_DISABLE_PLUGIN_AUTOLOAD="1"
    )
    return env


def _worker(sweep_file: Path, cwd: Path, *args: str, log: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "foldlab.cli", "sweep", "--config", str(sweep_file), *args],
        cwd=cwd,
        env=_env(),
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
    )


def _params_of(trials) -> list[tuple]:
    return sorted(tuple(sorted(t.params.items())) for t in trials)


# ------------------------------------------------------------------------------------ sweep files


def test_space_kinds_and_samplers():
    grid = parse_space(
        {
            "model.lr": [1e-3, 1e-2],
            "batch_size": {"map": {16: {"data.demos_per_batch": 2}, 32: {"data.demos_per_batch": 4}}},
        }
    )
    assert grid.is_grid and grid.size == 4
    assert isinstance(grid.sampler(0), optuna.samplers.GridSampler)
    assert grid.points()[1] == {"model.lr": 1e-3, "batch_size": 32}
    assert grid.overrides({"model.lr": 0.01, "batch_size": 32}) == {
        "model.lr": 0.01,
        "data.demos_per_batch": 4,
    }

    ranges = parse_space(
        {
            "model.lr": {"low": 1e-4, "high": 1e-1, "log": True},
            "model.embedding_dim": {"low": 8, "high": 64, "step": 8},
            "model.backbone.name": {"choices": ["small_cnn", "resnet18"]},
        }
    )
    assert not ranges.is_grid and ranges.size is None
    assert isinstance(ranges.sampler(0), optuna.samplers.TPESampler)
    kinds = {p.name: p.kind for p in ranges.params}
    assert kinds == {"model.lr": "float", "model.embedding_dim": "int", "model.backbone.name": "categorical"}
    study = optuna.create_study(sampler=ranges.sampler(0))
    for _ in range(5):
        values = ranges.suggest(study.ask())
        assert 1e-4 <= values["model.lr"] <= 1e-1
        assert values["model.embedding_dim"] in range(8, 65, 8)
        assert values["model.backbone.name"] in ("small_cnn", "resnet18")


@pytest.mark.parametrize(
    "space, message",
    [
        ({"model.lr": [1e-3], "model.margin": {"low": 0.1, "high": 0.8}}, "mixes grid axes ['model.lr']"),
        ({"lr": [1e-3]}, "'lr' does not start with a section of a fit config"),
        ({"model.lr": []}, "space.model.lr: a grid needs a non-empty list"),
        ({"model.lr": [[1, 2]]}, "grid value [1, 2] is a list"),
        ({"model.lr": [0.1, 0.1]}, "grid values repeat"),
        ({"model.lr": {"low": 0.0, "high": 1.0, "log": True}}, "a log range needs low > 0"),
        ({"model.lr": {"low": 1.0, "high": 0.5}}, "low (1.0) must be below high (0.5)"),
        ({"model.lr": {"low": 0.1, "hi": 0.5}}, "space.model.lr: expected {low, high}"),
        ({"model.lr": {"low": 0.1, "high": 0.5, "scale": "log"}}, "unknown keys ['scale']"),
        (
            {"bs": {"map": {16: {"data.demos_per_batch": 2}}, "grid": [16, 32]}},
            "values [32] are not keys of its map",
        ),
        ({"bs": {"map": {16: 2}}}, "space.bs.map.16: expected {dotted.key: value"),
        ({"model.lr": "0.1"}, "space.model.lr: expected a list (grid)"),
    ],
)
def test_bad_space_is_refused_naming_the_field(space, message):
    with pytest.raises(SweepError) as err:
        parse_space(space, Path("s.yaml"))
    assert message in str(err.value)
    assert "s.yaml" in str(err.value)


def test_bad_sweep_fields_are_refused(tmp_path):
    base = {"trainer": {}, "model": {}, "data": {}}
    ok = {"space": {"model.lr": [0.1]}}
    cases = [
        ({**ok, "n_trial": 3}, "unknown keys (accepted: base, overrides"),
        (
            {"space": {"model.lr": {"low": 0.1, "high": 1.0}}},
            "n_trials: a space with ranges or choices needs n_trials",
        ),
        (
            {**ok, "objective": {"direction": "up"}},
            "objective.direction: expected maximize or minimize, got 'up'",
        ),
        ({**ok, "logger": "tensorboard"}, "logger: expected one of wandb, csv, none, base"),
        (
            {**ok, "heartbeat": {"interval": 10, "grace": 5}},
            "heartbeat.grace: must exceed heartbeat.interval (10)",
        ),
        ({**ok, "overrides": {"trainr.max_steps": 3}}, "'trainr.max_steps' does not start with a section"),
        ({**ok, "n_trials": 0}, "n_trials: expected an integer >= 1, got 0"),
        ({"overrides": {}}, "space: missing"),
        (
            {**ok, "objective": {"metric": "progress/mae"}, "pruning": {"enabled": True}},
            "pruning.enabled: pruning needs a metric the trainer logs at validation",
        ),
    ]
    for raw, message in cases:
        with pytest.raises(SweepError) as err:
            parse_sweep(raw, Path("bad.yaml"), base_config=base)
        assert message in str(err.value), (raw, str(err.value))
    with pytest.raises(SweepError, match="base: config 'nope.yaml' not found"):
        parse_sweep({"base": "nope.yaml", **ok}, tmp_path / "s.yaml")
    with pytest.raises(SweepError, match="sweep file .* not found"):
        load_sweep(tmp_path / "missing.yaml")


def test_objective_direction_defaults_and_progress_metric_names():
    assert default_direction("val/loss") == "minimize"
    assert default_direction("progress/nominal/mae") == "minimize"
    assert default_direction("progress/rise_after_progress") == "minimize"
    assert default_direction("progress/spearman") == "maximize"
    assert default_direction("val/frac_pos_closer") == "maximize"
    assert default_direction("val/semi_hard_triplets") == "maximize"
    for metric, message in [
        ("progress/spearmann", "unknown progress metric 'spearmann'; accepted: spearman"),
        ("progress/a/b/c", "expected progress/<metric> or progress/<scenario>/<metric>"),
    ]:
        with pytest.raises(SweepError, match=message):
            parse_sweep({"space": {"model.lr": [0.1]}, "objective": {"metric": metric}}, base_config={})
    metrics = {
        "rows": {
            "nominal": {"method": {"mae": {"mean": 0.25}}},
            "all": {"method": {"spearman": {"mean": 0.9}}},
        }
    }
    assert progress_value(metrics, "progress/spearman") == 0.9
    assert progress_value(metrics, "progress/nominal/mae") == 0.25
    with pytest.raises(
        SweepError, match="no row 'pauses' in the evaluation \\(rows: \\['all', 'nominal'\\]\\)"
    ):
        progress_value(metrics, "progress/pauses/mae")
    with pytest.raises(SweepError, match="'kendall' is not a number in row 'all'"):
        progress_value(metrics, "progress/kendall")


def test_dotted_overrides_reach_class_path_blocks_and_registry_specs():
    config = {
        "model": {
            "class_path": "foldlab.models.tcn.TCNModule",
            "init_args": {"lr": 1e-3, "backbone": "small_cnn"},
        },
        "trainer": {"max_steps": 10},
    }
    out = apply_overrides(
        config, {"model.lr": 0.1, "model.backbone.pretrained": True, "trainer.max_steps": 2}
    )
    assert out["model"]["init_args"]["lr"] == 0.1
    assert out["model"]["init_args"]["backbone"] == {"name": "small_cnn", "pretrained": True}
    assert out["trainer"]["max_steps"] == 2
    assert config["model"]["init_args"]["lr"] == 1e-3  # the input is left as it was
    with pytest.raises(SweepError, match="trainer.max_steps is 10, not a mapping"):
        apply_overrides(config, {"trainer.max_steps.x": 1})


def test_trial_config_layers_and_reroots_outputs(tmp_path):
    sweep = _write(
        tmp_path / "s.yaml",
        {
            "base": str(QUICKSTART),
            "overrides": {"trainer.max_steps": 5, "model.lr": 0.5},
            "space": {
                "model.lr": [0.01, 0.02],
                "bs": {"map": {16: {"data.demos_per_batch": 2, "data.steps_per_demo": 8}}},
            },
            "logger": "wandb",
        },
    )
    spec = load_sweep(sweep, output_dir=tmp_path / "out")
    cfg = trial_config(spec, {"model.lr": 0.02, "bs": 16}, tmp_path / "out" / "trial_3")
    trial_dir = str(tmp_path / "out" / "trial_3")
    assert cfg["model"]["lr"] == 0.02  # the trial's value wins over the overrides
    assert cfg["trainer"]["max_steps"] == 5
    assert (cfg["data"]["demos_per_batch"], cfg["data"]["steps_per_demo"]) == (2, 8)
    assert cfg["evaluate_after_fit"] is False
    assert cfg["trainer"]["logger"] is False  # the sweep's loggers replace the base's
    assert cfg["trainer"]["default_root_dir"] == trial_dir
    callbacks = cfg["trainer"]["callbacks"]
    dirs = [cb["init_args"]["dirpath"] for cb in callbacks if "dirpath" in cb.get("init_args", {})]
    assert len(dirs) == 2 and all(d == f"{trial_dir}/checkpoints" for d in dirs)  # the quickstart's two
    assert "runs/quickstart" not in yaml.safe_dump(cfg)
    # The best config keeps the base's loggers and evaluation, rooted at <output_dir>/best.
    best = best_config(spec, {"model.lr": 0.02, "bs": 16}, tmp_path / "out" / "best")
    assert best["evaluate_after_fit"] is True
    assert [lg["init_args"]["save_dir"] for lg in best["trainer"]["logger"]] == [
        str(tmp_path / "out" / "best")
    ] * 2


def test_shipped_sweep_files():
    table2 = load_sweep(REPO / "configs" / "sweep" / "table2.yaml")
    assert table2.space.is_grid and table2.space.size == 4 * 3 * 3 * 3 * 4 * 3
    grid = table2.space.grid()
    assert grid["model.lr"] == [1e-4, 1e-3, 1e-2, 1e-1]
    assert grid["model.embedding_dim"] == [16, 32, 64]
    assert grid["model.eps_seconds"] == [0.5, 1.0, 3.0]
    assert grid["model.margin"] == [0.1, 0.2, 0.4, 0.8]
    assert grid["model.backbone.name"] == ["vgg16", "resnet18", "densenet121"]
    for size in (16, 32, 64):  # "batch size" = time steps per batch, each with all cameras
        o = table2.space.overrides({**table2.space.points()[0], "batch_size": size})
        assert o["data.demos_per_batch"] * o["data.steps_per_demo"] == size
    assert table2.base == (REPO / "configs" / "paper.yaml").resolve()
    assert (table2.metric, table2.direction) == ("val/frac_pos_closer", "maximize")
    from foldlab.registry import BACKBONES

    assert all(name in BACKBONES for name in grid["model.backbone.name"])
    paper_best = {
        "model.lr": 1e-3,
        "batch_size": 32,
        "model.embedding_dim": 32,
        "model.eps_seconds": 3.0,
        "model.margin": 0.2,
        "model.backbone.name": "densenet121",
    }
    assert paper_best in table2.space.points()

    quick = load_sweep(REPO / "configs" / "sweep" / "quick.yaml")
    assert quick.space.size == 4 and quick.base == QUICKSTART.resolve()


# ------------------------------------------------------------------------- storages and the worker


def test_storage_urls(tmp_path):
    assert isinstance(open_storage(f"journal:{tmp_path / 'a' / 'j.log'}"), optuna.storages.JournalStorage)
    assert (tmp_path / "a").is_dir()
    assert isinstance(open_storage(f"sqlite:///{tmp_path / 'b' / 'study.db'}"), optuna.storages.RDBStorage)
    with pytest.raises(SweepError, match="not a storage URL; accepted: journal:PATH, sqlite:///PATH"):
        open_storage(str(tmp_path / "study.db"))
    with pytest.raises(SweepError, match="storage 'nosuchdb://x': cannot open it"):
        open_storage("nosuchdb://x")
    spec = parse_sweep({"space": {"model.lr": [0.1]}, "output_dir": str(tmp_path / "o")}, base_config={})
    assert spec.storage_url == f"sqlite:///{(tmp_path / 'o' / 'study.db').resolve()}"


@pytest.mark.parametrize("kind", ["journal", "sqlite"])
def test_stale_running_trial_is_failed_and_queued_again(tmp_path, kind):
    storage = None if kind == "sqlite" else f"journal:{tmp_path / 'journal.log'}"
    spec = parse_sweep(_spec(tmp_path, {"model.lr": [0.1, 0.2]}, storage=storage), base_config={})
    study, storage = open_study(spec)
    claimed = _claim(study, storage, spec)  # a worker claims a grid point... and dies without a beat
    spec.space.suggest(claimed)
    beaten = _claim(study, storage, spec)  # this one's worker is alive and beats
    with beating(storage, trial_id_of(storage, study, beaten.number), interval=0.1):
        time.sleep(0.6)
        failed = fail_stale_trials(study, storage, grace=0.4)
    assert failed == [claimed.number]
    trials = study.get_trials()
    assert trials[claimed.number].state == TrialState.FAIL
    assert trials[beaten.number].state == TrialState.RUNNING
    retry = [t for t in trials if t.state == TrialState.WAITING]
    assert len(retry) == 1 and retry[0].system_attrs["failed_trial"] == claimed.number
    assert retry[0].system_attrs["fixed_params"] == {"model.lr": claimed.params["model.lr"]}


def test_in_process_sweep_results_and_study_checks(tmp_path):
    seen = []

    def objective(trial, config, trial_dir, spec):
        seen.append(trial.number)
        if config["model"]["margin"] == 0.4:
            raise RuntimeError("diverged")
        return config["model"]["lr"] * 10 + config["model"]["margin"]

    raw = _spec(tmp_path, {"model.lr": [0.1, 0.2], "model.margin": [0.1, 0.4]}, study_name="s")
    spec = parse_sweep(raw, base_config=yaml.safe_load(QUICKSTART.read_text()))
    outcome = run_sweep(spec, trial_function=objective, log=_quiet)
    assert (
        sorted(outcome.completed) == sorted(n for n in seen if n not in outcome.failed)
        and len(outcome.failed) == 2
    )
    res = outcome.results
    assert res.best_value == pytest.approx(2.1) and res.best_trial is not None
    best = yaml.safe_load(res.best_config.read_text())
    assert (best["model"]["lr"], best["model"]["margin"]) == (0.2, 0.1)
    assert best["trainer"]["default_root_dir"] == str(tmp_path / "out" / "best")
    rows = list(csv.DictReader(res.csv.open()))
    assert [r["state"] for r in rows] == ["complete", "complete", "fail", "fail"]
    assert float(rows[0]["val/frac_pos_closer"]) == pytest.approx(2.1)
    assert all("RuntimeError: diverged" in r["error"] for r in rows[2:])
    md = res.markdown.read_text()
    assert "2 complete, 2 fail (of 4)" in md and md.index("| 2.1 |") < md.index("| 1.1 |")
    for n in seen:
        assert yaml.safe_load((tmp_path / "out" / f"trial_{n}" / "sweep_trial.yaml").read_text())["model"][
            "lr"
        ] in (0.1, 0.2)
    # A second run of a finished study runs nothing.
    assert run_sweep(spec, trial_function=objective, log=_quiet).completed == []
    # A worker with another space on the same study is refused.
    other = parse_sweep({**raw, "space": {"model.lr": [0.3]}}, base_config={})
    with pytest.raises(SweepError, match="was made with another search space or objective"):
        open_study(other)


def test_consecutive_failures_stop_the_worker(tmp_path):
    spec = parse_sweep(_spec(tmp_path, {"model.lr": [0.1, 0.2, 0.3, 0.4]}), base_config={})

    def broken(trial, config, trial_dir, spec):
        raise KeyError("data.rooot")

    with pytest.raises(SweepError, match="3 trials in a row failed; the last .*KeyError: 'data.rooot'"):
        run_sweep(spec, trial_function=broken, log=_quiet)
    assert "3 fail (of 4)" in (tmp_path / "out" / "results.md").read_text()  # written on the way out
    assert not (tmp_path / "out" / "best_config.yaml").exists()


def test_range_sweep_runs_n_trials_with_tpe(tmp_path):
    raw = _spec(tmp_path, {"model.lr": {"low": 1e-4, "high": 1e-1, "log": True}}, n_trials=6)
    spec = parse_sweep({**raw, "objective": {"metric": "val/loss"}}, base_config={})
    assert spec.direction == "minimize"
    outcome = run_sweep(spec, trial_function=lambda t, c, d, s: abs(c["model"]["lr"] - 0.01), log=_quiet)
    assert len(outcome.completed) == 6
    study = optuna.load_study(study_name=spec.study_name, storage=open_storage(spec.storage_url))
    assert len(study.trials) == 6 and all(1e-4 <= t.params["model.lr"] <= 1e-1 for t in study.trials)


def test_many_worker_processes_claim_every_grid_point_once(tmp_path):
    # Three real workers race for a 3 x 2 grid in the default storage (SQLite next to the outputs); the trials
    # themselves are instant, so the claims collide as often as they can. A worker's first trial waits (30 s
    # at most) until a second worker has claimed one too: on a fast machine the first worker to start would
    # otherwise finish the whole grid before the others have imported foldlab.
    (tmp_path / "fast_objective.py").write_text(
        textwrap.dedent(
            """
            import os, time
            def objective(trial, config, trial_dir, spec):
                seen = trial_dir.parent / "workers"
                seen.mkdir(exist_ok=True)
                (seen / str(os.getpid())).touch()
                deadline = time.monotonic() + 30
                while len(list(seen.iterdir())) < 2 and time.monotonic() < deadline:
                    time.sleep(0.05)
                time.sleep(0.05)
                return config["model"]["lr"] + config["model"]["margin"]
            """
        )
    )
    sweep = _write(
        tmp_path / "s.yaml",
        _spec(
            tmp_path,
            {"model.lr": [1, 2, 3], "model.margin": [0.1, 0.2]},
            objective={"function": "fast_objective:objective"},
            storage=None,
        ),
    )
    procs = [_worker(sweep, tmp_path, log=tmp_path / f"w{i}.log") for i in range(3)]
    for i, p in enumerate(procs):
        assert p.wait(timeout=120) == 0, (tmp_path / f"w{i}.log").read_text()
    study = optuna.load_study(study_name="s", storage=open_storage(load_sweep(sweep).storage_url))
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 6
    assert len({t.user_attrs["foldlab:worker"] for t in study.trials}) >= 2  # the work was shared
    assert _params_of(study.trials) == sorted(
        {tuple(sorted(p.items())) for p in load_sweep(sweep).space.points()}
    )


_RESULTS_WRITER = """
import sys, time
from foldlab.sweep import load_sweep, open_study, write_results
spec = load_sweep(sys.argv[1])
study, _ = open_study(spec, create=False)
start = float(sys.argv[2])
while time.time() < start:  # both writers start at the same instant
    time.sleep(0.002)
for _ in range(int(sys.argv[3])):
    write_results(study, spec)
"""


def _read_results_whole(out: Path, n_rows: int) -> None:
    """Each results file as a reader finds it at any moment: complete, never empty or cut short."""
    rows = list(csv.DictReader(io.StringIO((out / "results.csv").read_text())))
    assert len(rows) == n_rows and all(r["state"] == "complete" and r["trial_dir"] for r in rows), rows
    md = (out / "results.md").read_text()
    assert md.startswith("# Sweep") and md.endswith("\n") and "Best: trial" in md, md[-200:]
    best = yaml.safe_load((out / "best_config.yaml").read_text())
    assert isinstance(best, dict) and "model" in best and "trainer" in best


def test_workers_stopping_together_leave_whole_result_files(tmp_path):
    # Two workers write the study's results at the same instant, again and again, while a reader reads them:
    # every file is replaced in one step, so the reader sees an old or a new file, never a torn one.
    (tmp_path / "fast_objective.py").write_text(
        "def objective(trial, config, trial_dir, spec):\n    return config['model']['lr']\n"
    )
    sweep = _write(
        tmp_path / "s.yaml",
        _spec(
            tmp_path,
            {"model.lr": [1, 2, 3], "model.margin": [0.1, 0.2]},
            objective={"function": "fast_objective:objective"},
            plots=False,
        ),
    )
    sys.path.insert(0, str(tmp_path))
    try:
        run_sweep(load_sweep(sweep), log=_quiet)
    finally:
        sys.path.remove(str(tmp_path))
    out = tmp_path / "out"
    _read_results_whole(out, 6)
    start = time.time() + 4.0  # time for both to import foldlab and load the study
    writers = [
        subprocess.Popen(
            [sys.executable, "-c", _RESULTS_WRITER, str(sweep), str(start), "60"],
            cwd=tmp_path,
            env=_env(),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )
        for _ in range(2)
    ]
    reads = 0
    try:
        while any(w.poll() is None for w in writers):
            _read_results_whole(out, 6)
            reads += 1
    finally:
        for w in writers:
            if w.poll() is None:
                w.kill()
    for w in writers:
        assert w.wait(timeout=60) == 0, w.stdout.read().decode()[-2000:]
    _read_results_whole(out, 6)
    assert reads > 50
    assert not [f.name for f in out.iterdir() if f.name.endswith(".tmp") or ".tmp." in f.name]


def test_cli_dry_run_and_report(tmp_path, capsys):
    import argparse

    from foldlab.commands import sweep as command

    sweep = _write(tmp_path / "s.yaml", _spec(tmp_path, {"model.lr": [0.1, 0.2]}))
    parser = argparse.ArgumentParser()
    command.configure(parser)
    assert command.run(parser.parse_args(["--config", str(sweep), "--dry-run"])) == 0
    out = capsys.readouterr().out
    assert "grid of 2 (2 trials)" in out and "default_root_dir: " + str(tmp_path / "out" / "trial_0") in out
    with pytest.raises(SweepError, match="no study 's' in journal:.*run the sweep first"):
        command.run(parser.parse_args(["--config", str(sweep), "--report"]))
    assert not (tmp_path / "out" / "results.md").exists()


# ------------------------------------------------------------------------------ plots, seeds


def test_report_draws_optunas_plots_linked_from_results(tmp_path):
    import argparse

    from foldlab.commands import sweep as command

    raw = _spec(tmp_path, {"model.lr": [0.1, 0.2], "model.margin": [0.1, 0.4]}, study_name="p")
    sweep = _write(tmp_path / "p.yaml", raw)
    spec = load_sweep(sweep)
    objective = lambda t, c, d, s: c["model"]["lr"] * 10 + c["model"]["margin"]  # noqa: E731
    run_sweep(spec, trial_function=objective, write_results=False, log=_quiet)
    out = tmp_path / "out"
    assert not (out / "plots").exists()
    parser = argparse.ArgumentParser()
    command.configure(parser)
    assert command.run(parser.parse_args(["--config", str(sweep), "--report"])) == 0  # on the existing study
    for name in ("history", "parallel_coordinate", "param_importances", "slice"):
        assert (out / "plots" / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        html = (out / "plots" / f"{name}.html").read_text()
        assert 'src="plotly.min.js"' in html  # offline: the bundle sits beside the pages
    assert (out / "plots" / "plotly.min.js").stat().st_size > 1_000_000
    md = (out / "results.md").read_text()
    assert "[html](plots/history.html), [png](plots/history.png)" in md
    assert "slices: [html](plots/slice.html)" in md and "![optimization history](plots/history.png)" in md


def _fake_evaluation(seed: int) -> dict:
    """A metrics.json as the evaluation writes it (the parts a trial records)."""
    return {
        "rows": {
            "nominal": {
                "verdict": {"status": "pass" if seed < 2 else "fail"},
                "method": {"mae": {"mean": 0.1 + 0.01 * seed}, "spearman": {"mean": 0.9}},
            },
            "fake_fold": {
                "verdict": {"status": "reported"},
                "method": {"rise_after_progress": {"mean": 0.2}},
            },
            "all": {"verdict": {"status": "-"}, "method": {"mae": {"mean": 0.2}}},
        },
        "embedding": {
            "align_kendall": 0.5 + seed / 10,
            "probe_demos": 3,
            "align_kendall_by_scenario": {
                "nominal": {"value": 0.8 + seed / 100, "ceiling": 0.98, "pairs": 4},
                "empty_table": {"value": None, "ceiling": None, "pairs": 0},
            },
        },
    }


def test_seeds_sweep_gives_mean_and_spread_of_every_verdict_and_metric(tmp_path):
    from foldlab.sweep.record import record_evaluation

    def objective(trial, config, trial_dir, spec):
        seed = config["seed_everything"]
        record_evaluation(trial, _fake_evaluation(seed))
        return 1.0 + seed + config["model"]["margin"]

    space = {
        "recipe": {"map": {"a": {"model.margin": 0.1}, "b": {"model.margin": 0.4}}},
        "seed": {"map": {s: {"seed_everything": s, "data.seed": s} for s in range(3)}},
    }
    spec = parse_sweep(_spec(tmp_path, space, seeds="seed", plots=False), base_config={})
    res = run_sweep(spec, trial_function=objective, log=_quiet).results
    rows = list(csv.DictReader(res.csv.open()))
    assert len(rows) == 6 and {r["verdict/nominal"] for r in rows} == {"pass", "fail"}
    assert {r["passed"] for r in rows} == {"0", "1"} and "embedding/align_kendall" in rows[0]
    stats = {(r["group"], r["quantity"]): r for r in csv.DictReader(res.seeds_csv.open())}
    b = {q: stats[("recipe=b", q)] for g, q in stats if g == "recipe=b"}
    assert float(b["val/frac_pos_closer"]["mean"]) == pytest.approx(2.4)
    assert float(b["val/frac_pos_closer"]["std"]) == pytest.approx(1.0)
    assert (b["val/frac_pos_closer"]["n"], b["val/frac_pos_closer"]["seeds"]) == ("3", "0 1 2")
    assert float(b["verdict/nominal"]["mean"]) == pytest.approx(2 / 3)
    assert float(b["passed"]["mean"]) == pytest.approx(2 / 3)
    assert float(b["nominal/mae"]["mean"]) == pytest.approx(0.11)
    assert float(b["nominal/mae"]["std"]) == pytest.approx(0.01)
    assert float(b["embedding/align_kendall"]["mean"]) == pytest.approx(0.6)
    assert float(b["embedding/align_kendall/nominal"]["mean"]) == pytest.approx(0.81)  # by scenario, too
    assert "embedding/align_kendall/empty_table" not in b  # no value: nothing to average
    assert "verdict/fake_fold" in b and b["verdict/fake_fold"]["n"] == "0"  # reported: no threshold, no rate
    md = res.markdown.read_text()
    section = md[md.index("## Over seeds (`seed`)") :]
    assert section.index("recipe=b (3 seeds)") < section.index("recipe=a (3 seeds)")  # best mean first
    assert "| val/frac_pos_closer | 2.4 ± 1 | 2.1 ± 1 |" in section
    assert "| nominal/mae | 0.11 ± 0.01 | 0.11 ± 0.01 |" in section


def test_a_paired_sweep_compares_each_value_with_the_first_seed_by_seed(tmp_path):
    """``paired: recipe``: within each look, recipe b minus recipe a on the seeds both completed. The seeds
    move every run by far more than the recipes differ (1 per seed against 0.3), which the groups' spread
    shows and the paired differences do not."""
    from foldlab.sweep.record import record_evaluation

    def objective(trial, config, trial_dir, spec):
        seed, margin = config["seed_everything"], config["model"]["margin"]
        metrics = _fake_evaluation(seed + (1 if margin > 0.2 else 0))  # b passes nominal one seed later
        record_evaluation(trial, metrics)
        return 1.0 + seed + margin + (0.5 if config["data"]["root"] == "shifted" else 0.0)

    space = {
        "recipe": {"map": {"a": {"model.margin": 0.1}, "b": {"model.margin": 0.4}}},
        "look": {"map": {"training": {"data.root": "training"}, "shifted": {"data.root": "shifted"}}},
        "seed": {"map": {s: {"seed_everything": s, "data.seed": s} for s in range(3)}},
    }
    spec = parse_sweep(_spec(tmp_path, space, seeds="seed", paired="recipe", plots=False), base_config={})
    res = run_sweep(spec, trial_function=objective, log=_quiet).results
    rows = list(csv.DictReader((res.csv.parent / "paired.csv").open()))
    cell = {(r["context"], r["quantity"]): r for r in rows}
    assert {r["value"] for r in rows} == {"b"} and {r["baseline"] for r in rows} == {"a"}
    assert {r["context"] for r in rows} == {"look=training", "look=shifted"}  # the look is held
    for look in ("training", "shifted"):
        d = cell[(f"look={look}", "val/frac_pos_closer")]
        assert float(d["mean"]) == pytest.approx(0.3) and float(d["std"]) == pytest.approx(0.0, abs=1e-12)
        assert (d["n"], d["seeds"]) == ("3", "0 1 2")
        # b is _fake_evaluation(seed + 1): nominal fails from seed 1, where a fails from seed 2
        assert float(cell[(f"look={look}", "passed")]["mean"]) == pytest.approx(-1 / 3)
        assert float(cell[(f"look={look}", "nominal/mae")]["mean"]) == pytest.approx(0.01)
    md = res.markdown.read_text()
    section = md[md.index("## Paired by seed (`seed`) along `recipe`: each value minus `a`"):]
    assert "| seeds with more / as many / fewer verdicts | 0 / 2 / 1 | 0 / 2 / 1 |" in section
    assert "look=training: b − a (3 seeds)" in section


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        ({"paired": "recipe"}, "needs `seeds:` too"),
        ({"seeds": "seed", "paired": "seed"}, "not a parameter of the space other than the seeds"),
        ({"seeds": "seed", "paired": "lr"}, "not a parameter of the space other than the seeds"),
        ({"seeds": "seed", "paired": "solo"}, "needs at least two values"),
    ],
)
def test_bad_paired_options_are_clear_errors(tmp_path, extra, match):
    space = {
        "recipe": {"map": {"a": {"model.margin": 0.1}, "b": {"model.margin": 0.4}}},
        "solo": {"map": {"x": {"model.lr": 0.001}}},
        "seed": {"map": {0: {"seed_everything": 0}, 1: {"seed_everything": 1}}},
    }
    with pytest.raises(SweepError, match=match):
        parse_sweep(_spec(tmp_path, space, **extra), base_config={})


def test_packaged_sweep_by_name_from_an_empty_folder(tmp_path, monkeypatch, capsys):
    import argparse

    from foldlab.commands import sweep as command

    monkeypatch.chdir(tmp_path)
    parser = argparse.ArgumentParser()
    command.configure(parser)
    assert command.run(parser.parse_args(["--config", "sweep/seeds", "--dry-run", "--out", "o"])) == 0
    out = capsys.readouterr().out
    assert "study 'seeds': grid of 3 (3 trials)" in out
    assert "every trial is also evaluated on the test split" in out and "mean and spread over 'seed'" in out
    assert "default_root_dir: o/trial_0" in out and not list(tmp_path.iterdir())  # a dry run writes nothing


def test_shipped_seeds_sweep_file():
    seeds = load_sweep(REPO / "configs" / "sweep" / "seeds.yaml")
    assert (seeds.seeds, seeds.evaluate_split, seeds.space.size) == ("seed", "test", 3)
    assert seeds.space.overrides({"seed": 2}) == {"seed_everything": 2, "data.seed": 2}
    with pytest.raises(SweepError, match="seeds: 'sed' is not a parameter of the space"):
        parse_sweep({"space": {"model.lr": [0.1]}, "seeds": "sed"}, Path("s.yaml"), base_config={})
    with pytest.raises(SweepError, match="evaluate.split: expected one of val, test, got 'train'"):
        parse_sweep({"space": {"model.lr": [0.1]}, "evaluate": {"split": "train"}}, base_config={})


# ------------------------------------------------------------------------------ pruning (Lightning)


def test_pruning_callback_stops_a_bad_run_at_validation(tmp_path):
    import lightning.pytorch as pl
    import torch

    from foldlab.sweep.objective import _pruning_callback

    class Tiny(pl.LightningModule):
        def __init__(self, score: float) -> None:
            super().__init__()
            self.layer = torch.nn.Linear(2, 1)
            self.score = score

        def training_step(self, batch, i):
            return self.layer(batch[0]).pow(2).mean()

        def validation_step(self, batch, i):
            self.log("val/x", self.score)

        def configure_optimizers(self):
            return torch.optim.SGD(self.parameters(), lr=0.01)

    loader = torch.utils.data.DataLoader(torch.utils.data.TensorDataset(torch.randn(8, 2)), batch_size=2)
    study = optuna.create_study(direction="maximize", pruner=optuna.pruners.MedianPruner(n_startup_trials=1))
    first = study.ask()
    for step in range(1, 9):
        first.report(1.0, step)
    study.tell(first, 1.0)

    def run(score: float):
        trial = study.ask()
        cb = _pruning_callback(trial, "val/x")
        trainer = pl.Trainer(
            max_steps=8,
            val_check_interval=2,
            callbacks=[cb],
            logger=False,
            enable_checkpointing=False,
            enable_progress_bar=False,
            enable_model_summary=False,
            num_sanity_val_steps=0,
        )
        trainer.fit(Tiny(score), train_dataloaders=loader, val_dataloaders=loader)
        return trial, cb, trainer

    trial, cb, trainer = run(0.0)  # below the median of the first trial: pruned at the first validation
    assert trainer.global_step == 2 and trial.number in [t.number for t in study.trials]
    with pytest.raises(optuna.TrialPruned, match="pruned at step 2"):
        cb.check_pruned()
    trial, cb, trainer = run(2.0)  # above it: runs to the end
    cb.check_pruned()
    assert trainer.global_step == 8
    assert study.trials[trial.number].intermediate_values == {2: 2.0, 4: 2.0, 6: 2.0, 8: 2.0}


def test_wandb_groups_trials_by_study_and_stays_offline(tmp_path, monkeypatch):
    from lightning.pytorch.loggers import CSVLogger, WandbLogger

    from foldlab.sweep.objective import _loggers

    spec = parse_sweep(
        _spec(
            tmp_path,
            {"model.lr": [0.1]},
            logger="wandb",
            study_name="table2",
            wandb={"project": "fold", "tags": ["t2"]},
        ),
        base_config={},
    )
    trial = optuna.create_study().ask()
    trial.suggest_categorical("model.lr", [0.1])
    monkeypatch.delenv("WANDB_MODE", raising=False)
    csv_logger, wandb_logger = _loggers(spec, trial, tmp_path / "trial_0")
    assert isinstance(csv_logger, CSVLogger) and isinstance(wandb_logger, WandbLogger)
    init = wandb_logger._wandb_init  # what wandb.init will get; the run itself starts at the first log
    assert (init["group"], init["name"], init["project"], init["tags"]) == (
        "table2",
        "trial_0",
        "fold",
        ["t2"],
    )
    assert init["config"] == {"study": "table2", "trial": 0, "model.lr": 0.1}
    assert wandb_logger._offline is True
    monkeypatch.setenv("WANDB_MODE", "online")  # the user's choice is respected
    assert _loggers(spec, trial, tmp_path / "trial_0")[1]._offline is False


# ---------------------------------------------------------------- real training trials, real processes


def _tiny_training_sweep(tmp_path: Path, data: Path, **extra) -> Path:
    return _write(
        tmp_path / "tiny.yaml",
        {
            "base": str(QUICKSTART),
            "overrides": {
                "data.root": str(data),
                "data.synthesize": None,
                "data.image_size": 32,
                "data.demos_per_batch": 2,
                "data.steps_per_demo": 2,
                "data.batches_per_epoch": 1,
                "data.val_batches": 1,
                "trainer.max_steps": 1,
                "trainer.val_check_interval": 1,
                "trainer.log_every_n_steps": 1,
                "trainer.enable_progress_bar": False,
                "trainer.enable_model_summary": False,
                "model.fc_dim": 32,
                "model.conv_channels": [8, 8, 8, 8],
                "model.embedding_dim": 8,
            },
            "space": {"model.lr": [1e-3, 1e-2], "model.margin": [0.1, 0.4]},
            "objective": {"metric": "val/frac_pos_closer", "direction": "maximize"},
            "logger": "csv",
            "output_dir": str(tmp_path / "out"),
            "heartbeat": {"interval": 1, "grace": 2},
            **extra,
        },
    )


GRID = sorted((("model.lr", lr), ("model.margin", m)) for lr in (1e-3, 1e-2) for m in (0.1, 0.4))


@pytest.mark.slow
def test_two_worker_processes_train_every_grid_point_once(tmp_path, tiny_dataset):
    sweep = _tiny_training_sweep(tmp_path, tiny_dataset, storage=f"journal:{tmp_path / 'journal.log'}")
    procs = [_worker(sweep, tmp_path, log=tmp_path / f"w{i}.log") for i in range(2)]
    for i, p in enumerate(procs):
        assert p.wait(timeout=240) == 0, (tmp_path / f"w{i}.log").read_text()[-3000:]
    study = optuna.load_study(study_name="tiny", storage=open_storage(f"journal:{tmp_path / 'journal.log'}"))
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 4
    assert _params_of(study.trials) == GRID
    for t in study.trials:  # the objective is the metric the trainer logged at its last validation
        rows = [
            r
            for r in csv.DictReader((Path(t.user_attrs["foldlab:trial_dir"]) / "csv" / "metrics.csv").open())
            if r.get("val/frac_pos_closer")
        ]
        assert rows and float(rows[-1]["val/frac_pos_closer"]) == pytest.approx(t.value)
        assert list((Path(t.user_attrs["foldlab:trial_dir"]) / "checkpoints").glob("*.ckpt"))
    assert not (tmp_path / "runs").exists()  # nothing was written where the base config would have
    workers = {t.user_attrs["foldlab:worker"] for t in study.trials}
    print(
        "trials per worker: "
        f"{[sum(t.user_attrs['foldlab:worker'] == w for t in study.trials) for w in workers]}"
    )


@pytest.mark.slow
def test_killed_sweep_resumes_without_rerunning_completed_trials(tmp_path, tiny_dataset):
    # Default storage (SQLite next to the outputs); pruning on, with too few trials to ever prune.
    sweep = _tiny_training_sweep(tmp_path, tiny_dataset, pruning={"enabled": True, "startup_trials": 10})
    url = load_sweep(sweep).storage_url
    proc = _worker(sweep, tmp_path, log=tmp_path / "first.log")
    watch = None
    deadline = time.monotonic() + 180
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
            if "trial 0:" not in (tmp_path / "first.log").read_text():
                continue  # the worker has not made the study yet: its tables may be half-created
            if watch is None:
                watch = optuna.load_study(study_name="tiny", storage=open_storage(url))
            trials = watch.get_trials(deepcopy=False)
            done = [t for t in trials if t.state == TrialState.COMPLETE]
            busy = [t for t in trials if t.state == TrialState.RUNNING]
            if done and busy and f"trial {busy[0].number}: {{" in (tmp_path / "first.log").read_text():
                proc.send_signal(signal.SIGKILL)  # mid-trial: one point done, the next one building/training
                break
        assert proc.wait(timeout=30) == -signal.SIGKILL, (tmp_path / "first.log").read_text()[-3000:]
    finally:
        if proc.poll() is None:
            proc.kill()
    before = {t.number: t for t in watch.get_trials() if t.state == TrialState.COMPLETE}
    running = [t for t in watch.get_trials() if t.state == TrialState.RUNNING]
    assert len(before) >= 1 and len(running) == 1

    again = _worker(sweep, tmp_path, log=tmp_path / "second.log")
    assert again.wait(timeout=240) == 0, (tmp_path / "second.log").read_text()[-3000:]
    trials = optuna.load_study(study_name="tiny", storage=url).get_trials()
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    assert _params_of(complete) == GRID  # the grid finished, each point once
    for n, t in before.items():  # completed trials were not re-run
        assert trials[n].state == TrialState.COMPLETE and trials[n].datetime_complete == t.datetime_complete
    killed = trials[running[0].number]
    assert killed.state == TrialState.FAIL
    retry = [t for t in complete if t.system_attrs.get("failed_trial") == killed.number]
    assert len(retry) == 1 and retry[0].params == killed.params == killed.system_attrs["fixed_params"]
    assert len(trials) == 5
    for t in complete:  # the validation value reached Optuna at the trainer's global step (max_steps=1)
        assert t.intermediate_values == {1: pytest.approx(t.value)}

    results = (tmp_path / "out" / "results.md").read_text()
    assert "4 complete, 1 fail (of 4)" in results
    best = max(complete, key=lambda t: (t.value, -t.number))
    config = yaml.safe_load((tmp_path / "out" / "best_config.yaml").read_text())
    assert (config["model"]["lr"], config["model"]["margin"]) == (
        best.params["model.lr"],
        best.params["model.margin"],
    )
    assert config["trainer"]["default_root_dir"] == str(tmp_path / "out" / "best")
    assert config["data"]["root"] == str(tiny_dataset)
    from foldlab.train import build_cli

    cli = build_cli(config, run=False)  # a ready `fit` config: LightningCLI accepts it as it is
    assert cli.model.hparams.lr == best.params["model.lr"]


@pytest.mark.slow
def test_trial_selected_on_a_progress_metric_of_the_val_split(tmp_path, tiny_dataset):
    # One real training run, then the evaluation harness on the val split; the objective is its mean Spearman.
    sweep = _tiny_training_sweep(
        tmp_path,
        tiny_dataset,
        objective={"metric": "progress/spearman"},
        space={"model.lr": [1e-3]},
        storage=f"journal:{tmp_path / 'journal.log'}",
    )
    outcome = run_sweep(load_sweep(sweep), log=_quiet)
    assert outcome.completed == [0], outcome
    metrics = json.loads((tmp_path / "out" / "trial_0" / "evaluation" / "metrics.json").read_text())
    assert metrics["dataset"]["split"] == "val"
    assert outcome.results.best_value == pytest.approx(metrics["rows"]["all"]["method"]["spearman"]["mean"])


@pytest.mark.slow
def test_seeds_sweep_of_real_trials_records_their_test_split_evaluation(tmp_path, tiny_dataset):
    seeds = {"map": {s: {"seed_everything": s, "data.seed": s} for s in (0, 1)}}
    sweep = _tiny_training_sweep(
        tmp_path,
        tiny_dataset,
        space={"seed": seeds},
        seeds="seed",
        evaluate={"split": "test"},
        plots=False,
        storage=f"journal:{tmp_path / 'journal.log'}",
    )
    outcome = run_sweep(load_sweep(sweep), log=_quiet)
    assert sorted(outcome.completed) == [0, 1], outcome
    study = optuna.load_study(study_name="tiny", storage=open_storage(f"journal:{tmp_path / 'journal.log'}"))
    evaluations = []
    for t in study.trials:
        metrics = json.loads(
            (tmp_path / "out" / f"trial_{t.number}" / "evaluation_test" / "metrics.json").read_text()
        )
        assert metrics["dataset"]["split"] == "test"
        assert t.user_attrs["foldlab:verdicts"] == {
            s: r["verdict"]["status"] for s, r in metrics["rows"].items() if s != "all"
        }
        assert t.user_attrs["foldlab:metrics"]["all/mae"] == pytest.approx(
            metrics["rows"]["all"]["method"]["mae"]["mean"]
        )
        evaluations.append(metrics)
    stats = {r["quantity"]: r for r in csv.DictReader((tmp_path / "out" / "seeds.csv").open())}
    maes = [m["rows"]["all"]["method"]["mae"]["mean"] for m in evaluations]
    assert float(stats["all/mae"]["mean"]) == pytest.approx(sum(maes) / 2)
    assert stats["all/mae"]["n"] == "2" and stats["all/mae"]["group"] == "all"
    assert "## Over seeds (`seed`)" in (tmp_path / "out" / "results.md").read_text()
