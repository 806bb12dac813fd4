"""The figures' fixed layout (``plotting.MARGINS``) and its fallback to constrained layout."""

import dataclasses

import numpy as np
import pytest

from spherobot_drake import plotting
from spherobot_drake.simulation import simulate

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def short_run():
    return simulate("direction", duration=2.0)


@pytest.mark.parametrize("stem", list(plotting.FIGURES))
def test_every_figure_of_a_run_fits_the_fixed_layout(short_run, stem, tmp_path):
    path = tmp_path / f"{stem}.png"
    figure = plotting.FIGURES[stem](short_run)
    assert plotting.save_figure(figure, path) == "fixed"
    assert figure.get_layout_engine() is None
    assert path.read_bytes().startswith(PNG_SIGNATURE)
    # the file is drawn at the requested dpi: 7 x 4 in at 110 dpi for the one-axes figures
    if stem == "torques":
        assert figure.dpi == 110
        assert tuple(figure.bbox.size) == (770, 440)


def test_wide_tick_labels_fall_back_to_constrained_layout(short_run, tmp_path):
    # torques of 1e4 N·m: y tick labels such as "-20000" push the y label out of the figure
    wide = dataclasses.replace(short_run, torque=short_run.torque * 2e5)
    figure = plotting.torque_figure(wide)
    figure.set_dpi(110)
    figure.savefig(tmp_path / "fixed.png", dpi=110)
    assert not plotting.labels_fit(figure)
    assert figure.get_window_extent().x0 == 0
    assert figure.axes[0].yaxis.label.get_window_extent().x0 < 0
    figure = plotting.torque_figure(wide)
    assert plotting.save_figure(figure, tmp_path / "torques.png") == "constrained"
    assert plotting.labels_fit(figure)
    assert figure.axes[0].yaxis.label.get_window_extent().x0 >= 0


def test_labels_fit_sees_a_y_label_on_the_axes_to_its_left(short_run, tmp_path):
    # Fig. 6 has two columns: wide labels in the right column reach into the left one
    gamma = short_run.gamma.copy()  # its first two columns: the position (x, y) [m]
    gamma[:, 0:2] = -1.2e5 * np.linspace(0.0, 1.0, len(gamma))[:, None]
    wide = dataclasses.replace(short_run, gamma=gamma)  # y tick labels such as "-120000"
    figure = plotting.position_velocity_figure(wide)
    figure.set_dpi(110)
    figure.savefig(tmp_path / "fixed.png", dpi=110)
    left, right = figure.axes[0], figure.axes[1]
    label = right.yaxis.label.get_window_extent()
    assert label.x0 > 0  # inside the figure: only the neighbour check can catch it
    assert label.x0 < left.get_window_extent().x1
    assert not plotting.labels_fit(figure)


def test_save_figures_writes_the_stems_asked_for(short_run, tmp_path):
    paths = plotting.save_figures(short_run, tmp_path, prefix="d_", stems=["tilt", "fig5_path"])
    assert [p.name for p in paths] == ["d_tilt.png", "d_fig5_path.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d_fig5_path.png", "d_tilt.png"]
    assert np.all([p.stat().st_size > 5000 for p in paths])


def test_write_png_writes_the_pixels_of_savefig_as_rgb(short_run, tmp_path):
    from PIL import Image
    figure = plotting.position_velocity_figure(short_run)
    figure.set_dpi(110)
    figure.savefig(tmp_path / "savefig.png", dpi=110)
    plotting.write_png(figure, tmp_path / "mine.png")
    theirs, mine = Image.open(tmp_path / "savefig.png"), Image.open(tmp_path / "mine.png")
    assert (theirs.mode, mine.mode) == ("RGBA", "RGB")
    pixels = np.asarray(theirs)
    assert pixels[..., 3].min() == 255  # opaque: RGB loses nothing
    assert np.array_equal(np.asarray(mine), pixels[..., :3])
    assert mine.info == theirs.info  # Software (matplotlib's text) and dpi


def test_write_png_keeps_the_alpha_of_a_transparent_figure(short_run, tmp_path):
    from PIL import Image
    figure = plotting.tilt_figure(short_run)
    figure.set_dpi(100)
    figure.patch.set_alpha(0.4)
    figure.savefig(tmp_path / "savefig.png", dpi=100)
    plotting.write_png(figure, tmp_path / "mine.png")
    mine = Image.open(tmp_path / "mine.png")
    assert mine.mode == "RGBA"
    assert np.asarray(mine)[..., 3].min() < 255
    assert np.array_equal(np.asarray(mine), np.asarray(Image.open(tmp_path / "savefig.png")))
