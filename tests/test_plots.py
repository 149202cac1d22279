"""The paper's two figures drawn from a synthetic run log."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

import synthetic_run as synthetic
from cosim.errors import CosimError
from cosim.log import RunLogWriter, load_run
from cosim.plots import plot_errors, plot_trajectories

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    path = tmp_path_factory.mktemp("plots") / "run.mcap"
    with RunLogWriter(**synthetic.writer_arguments(path)) as writer:
        for tick in range(400):
            writer.write_step(tick, *synthetic.step(tick))
    return load_run(path)


def assert_drawn_png(path: Path) -> None:
    assert path.read_bytes()[:8] == PNG_MAGIC
    image = imread(path)
    height, width = image.shape[:2]
    assert width >= 800 and height >= 800
    # a drawn figure, not a blank canvas: many pixels differ from the white background
    assert np.mean(np.any(image[..., :3] < 0.9, axis=-1)) > 0.01


def test_trajectory_figure(log, tmp_path):
    out = plot_trajectories(log, tmp_path / "figures" / "fig2_trajectories.png")
    assert out == tmp_path / "figures" / "fig2_trajectories.png"
    assert_drawn_png(out)


def test_error_figure(log, tmp_path):
    out = plot_errors(log, tmp_path / "fig3_errors.png")
    assert_drawn_png(out)


def test_a_log_without_the_error_fields_is_refused(tmp_path):
    path = tmp_path / "bare.mcap"
    arguments = synthetic.writer_arguments(path)
    arguments["vessel_fields"] = {"x": 1, "y": 1, "psi": 1}
    with RunLogWriter(**arguments) as writer:
        for tick in range(3):
            t, vessels, fleet, edges = synthetic.step(tick)
            poses = {vessel_id: {name: record[name] for name in ("x", "y", "psi")} for vessel_id, record in vessels.items()}
            writer.write_step(tick, t, poses, fleet, edges)
    bare = load_run(path)
    assert_drawn_png(plot_trajectories(bare, tmp_path / "fig2.png"))
    with pytest.raises(CosimError) as error:
        plot_errors(bare, tmp_path / "fig3.png")
    assert str(error.value) == f"{path}: run log has no vessel field 'zeta', needed for the error plot"


def test_an_empty_log_is_refused(tmp_path):
    path = tmp_path / "empty.mcap"
    with RunLogWriter(**synthetic.writer_arguments(path)):
        pass
    empty = load_run(path)
    for plot in (plot_trajectories, plot_errors):
        with pytest.raises(CosimError) as error:
            plot(empty, tmp_path / "figure.png")
        assert str(error.value) == f"{path}: run log holds no steps to plot"
