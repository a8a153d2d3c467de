"""The registries and the three ways a third party registers an entry (file, entry point, class_path)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from foldlab import plugins
from foldlab import registry as reg
from foldlab.plugins import load_plugins
from foldlab.registry import ALIGNERS, Registry, RegistryError

REPO = Path(__file__).resolve().parents[1]

PLUGIN_SOURCE = textwrap.dedent(
    """
    from foldlab.aligners.base import Aligner
    from foldlab.registry import ALIGNERS

    @ALIGNERS.register(name="{name}")
    class {cls}(Aligner):
        '''A test aligner: canonical DTW under another name, with a marker argument.'''

        def __init__(self, marker: int = 0):
            super().__init__()
            self.marker = marker
            self._dtw = ALIGNERS.build("dtw")

        def align(self, query, expert):
            return self._dtw.align(query, expert)
    """
)


@pytest.fixture
def clean_aligners():
    """Leave ALIGNERS as it was: tests register throw-away entries."""
    for name in ALIGNERS.list():
        ALIGNERS.get(name)  # import the built-ins first: the snapshot must not hold entries not imported yet
    before = dict(ALIGNERS._entries)
    loaded = set(plugins._loaded)  # and forget the plugins loaded meanwhile, so that they load again later
    yield ALIGNERS
    ALIGNERS._entries.clear()
    ALIGNERS._entries.update(before)
    plugins._loaded.intersection_update(loaded)


def test_register_build_list_and_errors():
    r = Registry("things")

    @r.register(name="alpha_one")
    class Alpha:
        def __init__(self, x: int = 1):
            self.x = x

    @r.register
    def beta(y: int = 2):
        return ("beta", y)

    assert r.list() == ["alpha_one", "beta"]
    assert r.list("alpha*") == ["alpha_one"]
    assert r.list(exclude="alpha*") == ["beta"]
    assert r.build("alpha_one", x=5).x == 5
    assert r.build({"name": "alpha_one", "x": 7}).x == 7
    assert r.build("alpha_one", x=None).x == 1  # kwargs left None keep the default
    assert r.build("Alpha").x == 1  # a short class name resolves too
    assert r.build({"name": "beta", "y": 3}) == ("beta", 3)
    assert r.source("beta").startswith("module ") or r.source("beta") == "built-in"

    with pytest.raises(RegistryError, match="already registered"):
        r.register(name="beta")(lambda: None)
    r.register(name="beta", force=True)(lambda: "new")
    assert r.build("beta") == "new"

    with pytest.raises(RegistryError) as info:
        r.get("alpha_on")
    msg = str(info.value)
    assert "things" in msg and "'alpha_one'" in msg and "Did you mean" in msg and "beta" in msg

    with pytest.raises(RegistryError, match="accepts"):
        r.build("alpha_one", nope=1)
    with pytest.raises(RegistryError, match="needs 'name'"):
        r.build({"x": 1})


def test_builtin_registries_are_populated():
    assert {"dtw", "progress_dtw"} <= set(ALIGNERS.list())
    assert ALIGNERS.source("dtw") == reg.BUILTIN
    assert "semi_hard" in reg.MINERS
    assert "paper" in reg.FUSIONS
    assert {"densenet121", "vgg16", "resnet18", "resnet50"} <= set(reg.BACKBONES.list())


def test_plugin_file_named_in_env_registers_an_aligner(tmp_path, monkeypatch, clean_aligners):
    plugin = tmp_path / "my_env_aligner.py"
    plugin.write_text(PLUGIN_SOURCE.format(name="env_dtw", cls="EnvDTW"))
    monkeypatch.setenv("FOLDLAB_PLUGINS", str(tmp_path))
    load_plugins(autoload=False)
    aligner = ALIGNERS.build("env_dtw", marker=3)
    assert aligner.marker == 3
    assert str(plugin) in ALIGNERS.source("env_dtw")
    import numpy as np

    x = np.random.default_rng(0).normal(size=(6, 4))
    assert aligner.align(x, x).cost == pytest.approx(0.0)


def test_broken_plugin_is_reported_and_startup_goes_on(tmp_path, clean_aligners):
    bad = tmp_path / "broken_plugin.py"
    bad.write_text("raise RuntimeError('boom')\n")
    good = tmp_path / "good_plugin.py"
    good.write_text(PLUGIN_SOURCE.format(name="good_dtw", cls="GoodDTW"))
    with pytest.warns(RuntimeWarning, match="broken_plugin.*boom"):
        errors = load_plugins([str(bad), str(good)], autoload=False)
    assert any(e.name == "broken_plugin" and str(bad) in e.location for e in errors)
    assert "good_dtw" in ALIGNERS


def test_entry_point_plugin(tmp_path, monkeypatch, clean_aligners):
    # A real installed distribution: a package plus its .dist-info with entry_points.txt on sys.path.
    pkg = tmp_path / "thirdparty_align"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(PLUGIN_SOURCE.format(name="ep_dtw", cls="EntryPointDTW"))
    info = tmp_path / "thirdparty_align-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: thirdparty-align\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[foldlab.plugins]\nthirdparty = thirdparty_align\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    load_plugins(autoload=True)
    assert "ep_dtw" in ALIGNERS
    assert ALIGNERS.source("ep_dtw") == "entry point thirdparty (thirdparty-align)"
    sys.modules.pop("thirdparty_align", None)


def test_class_path_spec(tmp_path, monkeypatch):
    pkg = tmp_path / "cp_pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(
        PLUGIN_SOURCE.replace('@ALIGNERS.register(name="{name}")\n', "").format(cls="ClassPathDTW")
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    aligner = ALIGNERS.build({"class_path": "cp_pkg.ClassPathDTW", "init_args": {"marker": 9}})
    assert type(aligner).__name__ == "ClassPathDTW" and aligner.marker == 9
    with pytest.raises(RegistryError, match="cannot import class_path 'cp_pkg.Nope'"):
        ALIGNERS.build({"class_path": "cp_pkg.Nope"})
    sys.modules.pop("cp_pkg", None)


def test_example_plugin_listed_by_foldlab_registry():
    env = {**os.environ, "FOLDLAB_PLUGINS": ""}
    out = subprocess.run(
        [sys.executable, "-m", "foldlab.cli", "registry"],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "band_dtw" in out and "plugins/band_dtw.py" in out
    for name in ("progress_dtw", "semi_hard", "densenet121", "paper"):
        assert name in out


def test_unknown_option_in_a_spec_is_refused_with_the_accepted_ones():
    from foldlab.registry import MINERS

    with pytest.raises(RegistryError) as info:
        MINERS.build({"name": "semi_hard", "positivs": "all"})
    msg = str(info.value)
    assert "'positivs'" in msg and "did you mean 'positives'" in msg and "fallback" in msg
    with pytest.raises(RegistryError, match="unknown_thing"):
        MINERS.build({"class_path": "foldlab.miners.SemiHardMiner", "init_args": {"unknown_thing": 1}})
    assert MINERS.build({"name": "semi_hard", "positives": "all"}).positives == "all"
    miner = MINERS.build("random")
    assert MINERS.build(miner) is miner  # an object already built passes through


def test_the_static_table_of_built_ins_matches_what_the_modules_register():
    """The built-ins are listed without importing them: the table must name the module that registers each,
    and every built-in that foldlab's modules register must be in it."""
    import foldlab.aligners
    import foldlab.backbones
    import foldlab.fusion
    import foldlab.miners  # noqa: F401

    for registry in reg.REGISTRIES.values():
        for name, module in registry.builtins.items():
            assert registry.get(name).__module__ == module, (registry.name, name)
            assert registry.source(name) == reg.BUILTIN
        registered = {e.name for e in registry.entries() if e.source == reg.BUILTIN}
        assert registered == set(registry.builtins), registry.name


def test_foldlab_registry_lists_names_without_importing_torch(tmp_path):
    script = "import sys; from foldlab.cli import main; main(['registry']); print('torch' in sys.modules)"
    env = {**os.environ, "FOLDLAB_PLUGINS": ""}
    out = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, check=True
    ).stdout
    assert "semi_hard" in out and "densenet121" in out and "progress_dtw" in out
    assert out.strip().endswith("False")
