"""Packaging: the configs and the example plugin ship inside foldlab and resolve by name; one version; a wheel
that installs into a fresh venv and trains from an empty folder."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
import venv
from pathlib import Path

import pytest
import yaml

import foldlab
from foldlab.share import (
    ConfigNotFoundError,
    configs_dir,
    expand_config_args,
    packaged_configs,
    plugins_dir,
    resolve_config,
)

REPO = Path(__file__).resolve().parents[1]
SHIPPED = ["quickstart", "paper", "experiment/resnet18_frozen", "experiment/band_dtw_plugin", "sweep/quick",
           "sweep/table2"]


def test_packaged_configs_are_the_repositorys_top_level_folders() -> None:
    # The editable install maps foldlab.share.configs/plugins onto configs/ and plugins/: nothing is copied.
    assert configs_dir().resolve() == (REPO / "configs").resolve()
    assert plugins_dir().resolve() == (REPO / "plugins").resolve()
    assert (plugins_dir() / "band_dtw.py").is_file()
    names = [c.name for c in packaged_configs()]
    assert set(SHIPPED) <= set(names)
    assert all(c.description for c in packaged_configs()), [c.name for c in packaged_configs()]


def test_a_config_resolves_by_name_and_a_path_stays_a_path(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # an empty folder: no configs/ here
    root = configs_dir()
    assert resolve_config("quickstart") == str(root / "quickstart.yaml")
    assert resolve_config("configs/quickstart.yaml") == str(root / "quickstart.yaml")  # the README's command
    assert resolve_config("experiment/resnet18_frozen") == str(root / "experiment" / "resnet18_frozen.yaml")
    assert resolve_config("sweep/quick.yaml") == str(root / "sweep" / "quick.yaml")
    own = tmp_path / "quickstart.yaml"  # a file of one's own wins over the packaged one of that name
    own.write_text("seed_everything: 1\n")
    assert resolve_config("quickstart.yaml") == "quickstart.yaml"
    assert resolve_config(str(own)) == str(own)
    assert resolve_config("{trainer: {max_steps: 3}}") == "{trainer: {max_steps: 3}}"  # inline YAML
    with pytest.raises(ConfigNotFoundError, match=r"'quickstrat'.*Did you mean 'quickstart'.*foldlab config"):
        resolve_config("quickstrat")
    argv = ["fit", "--config", "paper", "-c=experiment/resnet18_frozen", "--model.lr", "0.1",
            "--config=x.yaml"]
    (tmp_path / "x.yaml").write_text("{}\n")
    assert expand_config_args(argv) == [
        "fit", "--config", str(root / "paper.yaml"), f"-c={root / 'experiment' / 'resnet18_frozen.yaml'}",
        "--model.lr", "0.1", "--config=x.yaml",
    ]


def test_foldlab_configs_lists_each_with_a_description(capsys) -> None:
    from foldlab.cli import main

    assert main(["configs", "--json"]) == 0
    table = {c["name"]: c for c in json.loads(capsys.readouterr().out)["configs"]}
    assert set(SHIPPED) <= set(table)
    assert table["quickstart"]["description"].startswith("foldlab quickstart")
    assert main(["configs", "experiment/*"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert any(line.startswith("experiment/resnet18_frozen ") for line in lines)
    assert not any(line.startswith("paper ") for line in lines)


def test_version_is_written_once_and_python_dash_m_works() -> None:
    from importlib.metadata import version

    text = (REPO / "pyproject.toml").read_text()
    assert 'dynamic = ["version"]' in text and not re.search(r"^version\s*=\s*\"", text, re.M)
    assert version("foldlab") == foldlab.__version__  # the installed metadata reads foldlab.__version__
    run = subprocess.run([sys.executable, "-m", "foldlab", "--version"], capture_output=True, text=True)
    assert run.returncode == 0 and run.stdout.strip() == f"foldlab {foldlab.__version__}", run.stderr


@pytest.mark.parametrize("name", ["quickstart", "paper"])
def test_both_shipped_configs_parse(name, capsys, monkeypatch, tmp_path) -> None:
    """`foldlab fit --config NAME --print_config`, in this process (LightningCLI exits after printing)."""
    from foldlab.train import run_lightning

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["foldlab"])
    with pytest.raises(SystemExit) as done:
        run_lightning(["fit", "--config", name, "--print_config"])
    assert done.value.code in (None, 0)
    printed = yaml.safe_load(capsys.readouterr().out)
    shipped = yaml.safe_load((configs_dir() / f"{name}.yaml").read_text())
    assert printed["model"]["backbone"] == {**printed["model"]["backbone"], **shipped["model"]["backbone"]}
    assert printed["data"]["augment"] == shipped["data"]["augment"]
    assert printed["trainer"]["max_steps"] == shipped["trainer"]["max_steps"]


@pytest.mark.parametrize("name", sorted(p.stem for p in (REPO / "configs" / "experiment").glob("*.yaml")))
def test_every_shipped_overlay_parses_over_the_quickstart(name, capsys, monkeypatch, tmp_path) -> None:
    """`foldlab fit --config quickstart --config experiment/NAME --print_config`, as each overlay's header
    says to run it: it parses, and every option it sets is in force (a misspelt one fails here)."""
    from foldlab.train import run_lightning

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["foldlab"])
    with pytest.raises(SystemExit) as done:
        run_lightning(["fit", "--config", "quickstart", "--config", f"experiment/{name}", "--print_config"])
    assert done.value.code in (None, 0)
    printed = yaml.safe_load(capsys.readouterr().out)
    overlay = yaml.safe_load((configs_dir() / "experiment" / f"{name}.yaml").read_text())
    for section in ("model", "data", "trainer", "evaluate_args"):
        for key, value in (overlay.get(section) or {}).items():
            assert _holds(printed[section][key], value), (section, key, printed[section][key])


def _holds(got, value) -> bool:
    """``got`` is ``value``, its mappings completed with defaults (every key given has the value given)."""
    if isinstance(value, dict):
        return isinstance(got, dict) and all(k in got and _holds(got[k], v) for k, v in value.items())
    if isinstance(value, list):
        return isinstance(got, list) and len(got) == len(value) and all(map(_holds, got, value))
    return got == value


@pytest.mark.parametrize("name", sorted(p.stem for p in (REPO / "configs" / "sweep").glob("*.yaml")))
def test_every_shipped_sweep_sets_only_options_that_exist(name, capsys, monkeypatch, tmp_path) -> None:
    """A packaged sweep loads, and its trials' configs parse as ``fit`` configs: the first trial's with every
    other point's overrides laid over it, so that a misspelt or removed option in any point fails here, not
    an hour into a study."""
    from foldlab.sweep import load_sweep
    from foldlab.sweep.configs import apply_overrides, trial_config
    from foldlab.train import run_lightning

    spec = load_sweep(configs_dir() / "sweep" / f"{name}.yaml", output_dir=str(tmp_path / "out"))
    space = spec.space
    points = space.points() if space.is_grid else [{p.name: p.values[0] if p.values else p.low
                                                   for p in space.params}]
    config = trial_config(spec, points[0], tmp_path / "trial")
    for point in points[1:]:
        config = apply_overrides(config, space.overrides(point))
    path = tmp_path / "trial.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["foldlab"])
    with pytest.raises(SystemExit) as done:
        run_lightning(["fit", "--config", str(path), "--print_config"])
    assert done.value.code in (None, 0)
    printed = yaml.safe_load(capsys.readouterr().out)
    for key, value in space.overrides(points[-1]).items():  # the last point's values are what was parsed
        node = printed
        for part in key.split("."):
            node = node["init_args"][part] if part not in node and "init_args" in node else node[part]
        assert node == value or value is None or isinstance(value, (dict, list)), (key, node, value)


def test_paper_yaml_states_what_the_paper_states() -> None:
    """Tables 1-2, Fig. 5 and Algorithm 1, as README's "paper.yaml against the paper" lists them."""
    cfg = yaml.safe_load((configs_dir() / "paper.yaml").read_text())
    model, data, trainer = cfg["model"], cfg["data"], cfg["trainer"]
    assert model["backbone"] == {"name": "densenet121", "pretrained": True, "freeze": True, "out_index": -1}
    assert (model["embedding_dim"], model["fc_dim"], model["margin"], model["eps_seconds"], model["lr"]) == (
        32, 2048, 0.2, 3.0, 1.0e-3)
    assert model["miner"]["name"] == "semi_hard" and model["miner"]["schedule"] == "constant"
    assert model["miner"]["difficulty_start"] == 0.0 and model["miner"]["positives"] == "hardest"
    assert data["augment"] is False and data["image_size"] == 224
    assert data["demos_per_batch"] * data["steps_per_demo"] == 32
    assert trainer["max_steps"] == 500 and "max_epochs" not in trainer  # Algorithm 1: an epoch is one step
    assert cfg["evaluate_args"]["aligner"] == {"name": "progress_dtw", "max_step": 10}


def _site_packages(python: Path) -> str:
    code = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    return subprocess.check_output([str(python), "-c", code], text=True).strip()


def _isolation_flags() -> list[str]:
    """Build with this venv's setuptools where it can make wheels (fast, offline), else let pip fetch one."""
    import importlib.util

    can = importlib.util.find_spec("setuptools.command.bdist_wheel") or importlib.util.find_spec("wheel")
    return ["--no-build-isolation"] if can else []  # setuptools < 70.1 needs the wheel package


def _build_wheel(dest: Path) -> Path:
    # From a copy of the sources, so that the build's build/ and *.egg-info stay out of the checkout.
    src = dest / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for folder in ("foldlab", "configs", "plugins"):
        shutil.copytree(REPO / folder, src / folder, ignore=ignore)
    for name in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy2(REPO / name, src / name)
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", *_isolation_flags(), "-q", "-w", str(dest),
         str(src)],
        check=True, capture_output=True, text=True,
    )
    (wheel,) = dest.glob("foldlab-*.whl")
    return wheel


@pytest.mark.slow
def test_wheel_installs_into_a_fresh_venv_and_trains_from_an_empty_folder(tmp_path, tiny_dataset) -> None:
    clock = {"start": time.perf_counter()}
    wheel = _build_wheel(tmp_path)
    clock["wheel"] = time.perf_counter()
    # A fresh venv that borrows this one's dependencies (torch & co, no download) through a .pth file, and
    # gets foldlab from the wheel alone: the checkout is on no path of it.
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    python = env_dir / ("Scripts" if os.name == "nt" else "bin") / "python"
    site = Path(_site_packages(python))
    (site / "deps.pth").write_text(_site_packages(Path(sys.executable)) + "\n")
    pip = [sys.executable, "-m", "pip", "--python", str(python)]  # this venv's pip installs into the new one
    subprocess.run([*pip, "install", "--no-deps", "-q", str(wheel)], check=True, capture_output=True,
                   text=True)
    clock["venv + install"] = time.perf_counter()
    foldlab_cmd = python.parent / "foldlab"
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {**os.environ, "WANDB_MODE": "offline", "PYTHONPATH": "", "FOLDLAB_DISABLE_PLUGIN_AUTOLOAD": "1"}

    def foldlab_in_empty(*args: str) -> subprocess.Popen:
        return subprocess.Popen([str(foldlab_cmd), *args], cwd=empty, env=env, text=True,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)

    # A few short steps on the tiny dataset, with the packaged quickstart, the packaged overlay that loads the
    # packaged example plugin (beside the config), and the evaluation after fit using that plugin's aligner.
    tiny = empty / "tiny.yaml"
    tiny.write_text(yaml.safe_dump({
        "trainer": {"max_steps": 3, "val_check_interval": 3, "enable_progress_bar": False,
                    "logger": [{"class_path": "lightning.pytorch.loggers.CSVLogger",
                                "init_args": {"save_dir": "runs/quickstart"}}]},
        "data": {"root": str(tiny_dataset), "synthesize": None, "image_size": 32, "demos_per_batch": 2,
                 "steps_per_demo": 4, "val_batches": 1, "split_fractions": [0.5, 0.17, 0.33]},
        "model": {"fc_dim": 64, "conv_channels": [16, 16, 16, 16]},
        "evaluate_args": {"aligner": {"name": "band_dtw"}, "probe_demos": 2, "pairs": 4, "cost_frames": 5,
                          "plots": False},
    }))
    jobs = {
        "print": foldlab_in_empty("fit", "--config", "quickstart", "--print_config"),
        "fit": foldlab_in_empty("fit", "--config", "quickstart", "--config", "experiment/band_dtw_plugin",
                                "--config", "tiny.yaml"),
    }
    out = {name: (job.communicate(timeout=240), job.returncode) for name, job in jobs.items()}
    clock["print_config + fit (side by side)"] = time.perf_counter()
    marks = list(clock.items())
    phases = (f"{k} {t - marks[i][1]:.1f} s" for i, (k, t) in enumerate(marks[1:]))
    import resource  # CPU seconds say more than wall time on a shared machine

    cpu = resource.getrusage(resource.RUSAGE_CHILDREN)
    print("wheel test phases:", ", ".join(phases), f"; subprocess CPU {cpu.ru_utime + cpu.ru_stime:.1f} s")
    for name, ((_, stderr), rc) in out.items():
        assert rc == 0, f"{name}: {stderr[-3000:]}"

    installed = subprocess.check_output(
        [str(python), "-c", "import foldlab.share as s; print(s.configs_dir()); print(s.plugins_dir())"],
        cwd=empty, env=env, text=True).split()
    assert all(Path(p).is_relative_to(site) for p in installed), installed  # the wheel's copies, not the repo
    printed = yaml.safe_load(out["print"][0][0])
    shipped = yaml.safe_load((REPO / "configs" / "quickstart.yaml").read_text())  # what the wheel copied
    assert all(printed["model"]["backbone"].get(k) == v for k, v in shipped["model"]["backbone"].items())
    assert printed["trainer"]["max_steps"] == shipped["trainer"]["max_steps"]
    assert "failed to load" not in out["fit"][0][1], out["fit"][0][1][-2000:]
    ckpts = empty / "runs" / "quickstart" / "checkpoints"
    assert (ckpts / "last.ckpt").is_file()
    assert "band_dtw" in (empty / "runs" / "quickstart" / "evaluation" / "metrics.json").read_text()


def test_umap_is_optional_and_interpret_falls_back_to_pca(monkeypatch) -> None:
    import numpy as np

    from foldlab.tools.interpret import project

    monkeypatch.setitem(sys.modules, "umap", None)  # as if umap-learn (the `interpret` extra) were missing
    x = np.random.default_rng(0).normal(size=(20, 8))
    with pytest.warns(UserWarning, match=r"umap-learn is not installed .*foldlab\[interpret\].*PCA"):
        out = project(x, "umap")
    np.testing.assert_allclose(out, project(x, "pca"))
    text = (REPO / "pyproject.toml").read_text()
    assert 'interpret = ["umap-learn' in text and '"umap-learn' not in text.split("[project.optional")[0]


def test_dependency_bounds_cover_what_the_code_calls() -> None:
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    deps = {re.split(r"[<>=\[ ]", d, maxsplit=1)[0]: d
            for d in tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]}
    assert "<" not in deps["torch"] and "<" not in deps["torchvision"]  # the machine's pip caps, not foldlab
    assert "<3" in deps["lightning"] and "<5" in deps["jsonargparse"]
    assert "optuna>=4.9" in deps["optuna"]  # RetryHeartbeatStaleTrialCallback (4.9), JournalFileBackend (4.0)
    from optuna.storages import RetryHeartbeatStaleTrialCallback  # noqa: F401
    from optuna.storages.journal import JournalFileBackend  # noqa: F401
