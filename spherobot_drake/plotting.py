"""Figures of a closed-loop run (the paper's Figs. 4–7, plus torques and tilt), with matplotlib.

Every function takes a :class:`SimulationResult` and returns a new ``matplotlib.figure.Figure``
drawn on the Agg canvas. No pyplot: nothing is registered in pyplot's global figure list, so
nothing leaks and no display is needed. :func:`save_figures` writes them all as PNG.
Importing this module does not import matplotlib (nor Drake): drawing the first figure does.
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # matplotlib is imported when a figure is drawn (it takes ~0.5 s)
    from matplotlib.figure import Figure

    from .run_result import SimulationResult

__all__ = ["velocity_figure", "path_figure", "position_velocity_figure", "alpha_p_figure",
           "torque_figure", "tilt_figure", "FIGURES", "MARGINS", "save_figure", "labels_fit",
           "save_figures", "import_matplotlib", "write_png", "PNG_COMPRESS_LEVEL"]

_REFERENCE = dict(color="k", linestyle="--", linewidth=1.0, zorder=3)  # on top of the robot


#: Fixed margins [in] of every figure: room for the y tick labels and label (left, and between
#: columns), the x tick labels and label (bottom), the title (top) and the last x tick label's
#: overhang (right); between rows of shared-x axes only the ticks. A fixed layout instead of
#: matplotlib's constrained layout, which measured every axis's tight bounding box twice per
#: save (about 30 % of a figure's CPU); the margins hold tick labels of up to six characters
#: (``-0.025``), as constrained layout gave the demo's figures (0.56-0.77 in left).
MARGINS = {"left": 0.82, "right": 0.12, "bottom": 0.5, "top": 0.34, "column_gap": 0.82,
           "row_gap": 0.15}


def import_matplotlib() -> None:
    """Import the parts of matplotlib the figures use (as drawing the first figure would), e.g.
    in a process that forks workers to draw them."""
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401
    import PIL.PngImagePlugin  # noqa: F401


def _figure(rows: int = 1, cols: int = 1, size: tuple[float, float] = (7.0, 4.0),
            **kwargs) -> tuple[Figure, np.ndarray]:
    width, height = size
    m = MARGINS
    axes_width = (width - m["left"] - m["right"] - (cols - 1) * m["column_gap"]) / cols
    axes_height = (height - m["bottom"] - m["top"] - (rows - 1) * m["row_gap"]) / rows
    grid = {"left": m["left"] / width, "right": 1.0 - m["right"] / width,
            "bottom": m["bottom"] / height, "top": 1.0 - m["top"] / height,
            "wspace": m["column_gap"] / axes_width, "hspace": m["row_gap"] / axes_height}
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    figure = Figure(figsize=size)
    FigureCanvasAgg(figure)
    axes = np.atleast_1d(figure.subplots(rows, cols, squeeze=False, gridspec_kw=grid,
                                         **kwargs)).ravel()
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return figure, axes


def _title(figure: Figure, result: SimulationResult, what: str) -> None:
    figure.suptitle(f"{result.scenario}: {what}")


def velocity_figure(result: SimulationResult) -> Figure:
    """Fig. 4: velocity components ẋ, ẏ [m/s] against the desired ones, vs time [s]."""
    figure, (ax,) = _figure()
    for i, (axis, color) in enumerate(zip("xy", ("C0", "C1"))):
        ax.plot(result.t, result.velocity[:, i], color=color, label=f"$\\dot {axis}$")
        ax.plot(result.t, result.v_ref[:, i], color=color, linestyle="--", linewidth=1.0,
                label=f"$\\dot {axis}_{{ref}}$")
    ax.set(xlabel="t [s]", ylabel="velocity [m/s]")
    ax.legend(loc="lower right")
    _title(figure, result, "velocity components and desired (Fig. 4)")
    return figure


def path_figure(result: SimulationResult) -> Figure:
    """Fig. 5: path y against x [m] with the reference path, equal axes."""
    figure, (ax,) = _figure(size=(5.5, 5.5))
    ax.plot(result.p_ref[:, 0], result.p_ref[:, 1], label="reference", **_REFERENCE)
    ax.plot(result.position[:, 0], result.position[:, 1], color="C0", label="robot")
    ax.plot(*result.position[0], "o", color="C0", label="start")
    ax.set(xlabel="x [m]", ylabel="y [m]", aspect="equal")
    ax.legend(loc="best")
    _title(figure, result, "path (Fig. 5)")
    return figure


def position_velocity_figure(result: SimulationResult) -> Figure:
    """Fig. 6: x, y [m] and ẋ, ẏ [m/s] against their references, vs time [s]."""
    figure, axes = _figure(2, 2, size=(9.0, 6.0), sharex=True)
    series = [(result.position, result.p_ref, "{} [m]"),
              (result.velocity, result.v_ref, "$\\dot {}$ [m/s]")]
    for row, (actual, reference, label) in enumerate(series):
        for col, axis in enumerate("xy"):
            ax = axes[2 * row + col]
            ax.plot(result.t, reference[:, col], label="reference", **_REFERENCE)
            ax.plot(result.t, actual[:, col], color=f"C{col}", label="robot")
            ax.set(ylabel=label.format(axis))
            if row == 1:
                ax.set(xlabel="t [s]")
    axes[0].legend(loc="best")
    _title(figure, result, "position and velocity components (Fig. 6)")
    return figure


def alpha_p_figure(result: SimulationResult) -> Figure:
    """Fig. 7: pendulum angle α_P [rad] vs time [s], with the gimbal-lock lines ±π/2."""
    figure, (ax,) = _figure()
    ax.plot(result.t, result.alpha[:, 1], color="C2", label="$\\alpha_P$")
    for sign in (1, -1):
        ax.axhline(sign * 0.5 * math.pi, color="r", linestyle=":",
                   label="$\\pm\\pi/2$" if sign > 0 else None)
    ax.set(xlabel="t [s]", ylabel="$\\alpha_P$ [rad]", ylim=(-1.9, 1.9))
    ax.legend(loc="lower right")
    _title(figure, result, "pendulum angle (Fig. 7)")
    return figure


def torque_figure(result: SimulationResult) -> Figure:
    """Actuator torques τ_D (spar) and τ_P (pendulum) [N·m] vs time [s]."""
    figure, (ax,) = _figure()
    for i, name in enumerate(("D", "P")):
        ax.plot(result.t, result.torque[:, i], color=f"C{i + 3}", label=f"$\\tau_{name}$")
    ax.set(xlabel="t [s]", ylabel="torque [N·m]")
    ax.legend(loc="best")
    _title(figure, result, "actuator torques")
    return figure


def tilt_figure(result: SimulationResult) -> Figure:
    """Commanded pendulum tilt β1 (magnitude) and β2 (direction) [rad] vs time [s]."""
    figure, axes = _figure(2, 1, size=(7.0, 5.0), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(result.t, result.beta[:, i], color=f"C{i + 5}")
        ax.set(ylabel=f"$\\beta_{i + 1}$ [rad]")
    axes[-1].set(xlabel="t [s]")
    _title(figure, result, "commanded tilt")
    return figure


#: Figure file stem -> function.
FIGURES: dict[str, Callable[[SimulationResult], Figure]] = {
    "fig4_velocity": velocity_figure,
    "fig5_path": path_figure,
    "fig6_position_velocity": position_velocity_figure,
    "fig7_alpha_p": alpha_p_figure,
    "torques": torque_figure,
    "tilt": tilt_figure,
}


def save_figure(figure: Figure, path: pathlib.Path, *, dpi: int = 110) -> str:
    """Save ``figure`` as PNG at ``dpi`` (:func:`write_png`) with the fixed layout
    (:data:`MARGINS`), or, when an axis label would fall outside the figure or onto the axes
    to its left (tick labels wider than the margins), again with matplotlib's constrained
    layout.

    Returns:
        The layout of the written file: ``"fixed"`` or ``"constrained"``.
    """
    figure.set_dpi(dpi)  # draw at the file's dpi, so the pixel positions below are the file's
    write_png(figure, path)
    if labels_fit(figure):
        return "fixed"
    figure.set_layout_engine("constrained")
    write_png(figure, path)
    return "constrained"


#: zlib level of the figures' PNGs: 3 encodes in about half the time of PIL's default 6
#: (0.15 against 0.27 s for the demo's 12 figures), and as RGB the files are still about 2 %
#: smaller than the RGBA ones at level 6 that ``savefig`` wrote.
PNG_COMPRESS_LEVEL = 3


def write_png(figure: Figure, path: pathlib.Path) -> None:
    """Draw ``figure`` on its Agg canvas at its dpi and write it to ``path`` as PNG: the
    pixels ``figure.savefig(path)`` writes, as RGB when every pixel is opaque (a quarter less
    to compress than RGBA), at zlib level :data:`PNG_COMPRESS_LEVEL`, with savefig's
    ``Software`` text and dpi."""
    import matplotlib
    from PIL import Image, PngImagePlugin
    figure.canvas.draw()
    buffer = figure.canvas.buffer_rgba()
    rgba = np.asarray(buffer)
    image = Image.frombuffer("RGBA", (rgba.shape[1], rgba.shape[0]), buffer, "raw", "RGBA", 0, 1)
    if rgba[..., 3].min() == 255:
        image = image.convert("RGB")  # in C: 1 ms, a tenth of numpy's copy of rgba[..., :3]
    info = PngImagePlugin.PngInfo()
    info.add_text("Software", f"Matplotlib version{matplotlib.__version__}, "
                  "https://matplotlib.org/")
    dpi = figure.dpi
    image.save(path, format="png", pnginfo=info, dpi=(dpi, dpi),
               compress_level=PNG_COMPRESS_LEVEL)


def labels_fit(figure: Figure) -> bool:
    """Whether, as last drawn, every axis label lies inside the figure: each y label right of
    the figure's left edge and of the axes to its left in its row, each x label above the
    bottom edge and the title below the top."""
    renderer = figure.canvas.get_renderer()
    boxes = [ax.get_window_extent(renderer) for ax in figure.axes]
    for ax, box in zip(figure.axes, boxes):
        left_of = [b.x1 for b in boxes if b.x1 <= box.x0 and b.y0 < box.y1 and box.y0 < b.y1]
        y_label = ax.yaxis.label.get_window_extent(renderer)
        x_label = ax.xaxis.label.get_window_extent(renderer)
        if y_label.x0 < max(left_of, default=0.0) or x_label.y0 < 0.0:
            return False
    title = getattr(figure, "_suptitle", None)
    return title is None or title.get_window_extent(renderer).y1 <= figure.bbox.y1


def save_figures(result: SimulationResult, directory: pathlib.Path, *, prefix: str = "",
                 dpi: int = 110, stems: Iterable[str] | None = None) -> list[pathlib.Path]:
    """Draw the figures of :data:`FIGURES` (all, or those of ``stems``) and save each as
    ``<prefix><stem>.png`` (:func:`save_figure`).

    Returns:
        The written paths, in the order of :data:`FIGURES` (or of ``stems``).
    """
    directory = pathlib.Path(directory)
    paths = []
    for stem in FIGURES if stems is None else stems:
        figure = FIGURES[stem](result)
        path = directory / f"{prefix}{stem}.png"
        save_figure(figure, path, dpi=dpi)
        # not figure.clear(): it re-initialises every axes (8 % of a figure's CPU), and the
        # figure is dropped here anyway
        paths.append(path)
    return paths
