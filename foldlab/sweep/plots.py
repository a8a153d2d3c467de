"""Optuna's own pictures of a study, in ``<output_dir>/plots``: HTML (plotly) and PNG (matplotlib).

Optimisation history, parallel coordinates, parameter importances (fANOVA) and one slice per searched
parameter (Table 2's, for ``configs/sweep/table2.yaml``). The PNGs need only matplotlib, so they are drawn
on a machine without a browser; the HTML needs plotly (``pip install 'foldlab[sweep]'``) and shares one
``plotly.min.js`` in the same folder, so it opens offline. Every file is written atomically: workers that
stop together each replace whole files.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from foldlab.atomic import atomic_write_text, atomic_write_with

__all__ = ["PLOTS", "Plot", "PlotFiles", "write_plots"]

# file stem -> (title, optuna.visualization function name)
PLOTS = {
    "history": ("optimization history", "plot_optimization_history"),
    "parallel_coordinate": ("parallel coordinates", "plot_parallel_coordinate"),
    "param_importances": ("parameter importances", "plot_param_importances"),
    "slice": ("slices", "plot_slice"),
}
PLOTLY_JS = "plotly.min.js"


@dataclass(frozen=True)
class Plot:
    """One picture: its title and the files written (None where it could not be drawn)."""

    name: str
    title: str
    png: Path | None = None
    html: Path | None = None


@dataclass
class PlotFiles:
    """The pictures of a study, and why any is missing."""

    folder: Path
    plots: list[Plot] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _kwargs(name: str, params: list[str], target_name: str) -> dict[str, Any]:
    kwargs: dict[str, Any] = {"target_name": target_name}
    if name in ("parallel_coordinate", "slice", "param_importances"):
        kwargs["params"] = params
    return kwargs


def _figure_of(axes: Any) -> Any:
    """The matplotlib figure behind what an ``optuna.visualization.matplotlib`` function returned."""
    if hasattr(axes, "figure"):
        return axes.figure
    return axes.flat[0].figure  # a grid of axes (slices of several parameters)


def _png(fn: Callable[..., Any], study: Any, kwargs: dict[str, Any], path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig = _figure_of(fn(study, **kwargs))
    try:
        fig.set_size_inches(max(6.4, fig.get_figwidth()), max(4.0, fig.get_figheight()))
        atomic_write_with(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png", bbox_inches="tight"))
    finally:
        plt.close(fig)
    return path


def _html(fn: Callable[..., Any], study: Any, kwargs: dict[str, Any], path: Path) -> Path:
    fig = fn(study, **kwargs)
    atomic_write_text(path, fig.to_html(include_plotlyjs="directory", full_html=True))
    return path


def _plotly_ready(folder: Path, notes: list[str]) -> bool:
    try:
        import plotly.offline
    except ImportError:
        notes.append("HTML plots need plotly (pip install 'foldlab[sweep]'); the PNGs are drawn without it")
        return False
    js = folder / PLOTLY_JS
    if not js.is_file():
        atomic_write_text(js, plotly.offline.get_plotlyjs())
    return True


def write_plots(
    study: Any, params: list[str], folder: Path, target_name: str = "Objective Value"
) -> PlotFiles:
    """Draw every plot of :data:`PLOTS` for ``study`` (its COMPLETE trials) into ``folder``; the objective is
    labelled ``target_name`` (the sweep's metric)."""
    import optuna
    import optuna.visualization as html_plots
    import optuna.visualization.matplotlib as png_plots
    from optuna.trial import TrialState

    files = PlotFiles(folder)
    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if not complete:
        files.notes.append("no completed trial yet: no plots")
        return files
    with_html = _plotly_ready(folder, files.notes)
    for name, (title, attr) in PLOTS.items():
        if name == "param_importances" and len(complete) < 2:
            files.notes.append(f"{title}: needs at least 2 completed trials")
            continue
        kwargs = _kwargs(name, params, target_name)
        png = html = None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            warnings.simplefilter("ignore", UserWarning)  # matplotlib on a one-value axis: nothing to act on
            try:
                png = _png(getattr(png_plots, attr), study, kwargs, folder / f"{name}.png")
                if with_html:
                    html = _html(getattr(html_plots, attr), study, kwargs, folder / f"{name}.html")
            except (ValueError, RuntimeError) as exc:  # e.g. importances of parameters that never varied
                files.notes.append(f"{title}: not drawn ({type(exc).__name__}: {exc})")
        if png is not None or html is not None:
            files.plots.append(Plot(name, title, png, html))
    return files
