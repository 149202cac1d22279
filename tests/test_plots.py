"""The run figures drawn from synthetic run logs, checked through matplotlib's objects: what
each panel must show (labels, one line per vessel in its colour, the log's numbers), not
only that a PNG came out."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.image import imread

from cosim.errors import CosimError
from cosim.log.reader import load_run
from cosim.log.writer import RunLogWriter
from cosim.plots import (
    draw_cpf_errors,
    draw_los_errors,
    draw_trajectories,
    plot_cpf_errors,
    plot_los_errors,
    plot_trajectories,
)

import synthetic_run as synthetic

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
STEPS = 400
LOS_VESSEL_FIELDS = {"x": 1, "y": 1, "psi": 1, "e_cross": 1, "u_err": 1}
LOS_FLEET_FIELDS = {"xi_spread": 1}


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    path = tmp_path_factory.mktemp("plots") / "run.mcap"
    with RunLogWriter(**synthetic.writer_arguments(path)) as writer:
        for tick in range(STEPS):
            synthetic.write_step(writer, tick, *synthetic.step(tick))
    return load_run(path)


def los_step(tick: int) -> tuple[float, dict, dict]:
    """A made-up LOS step: the synthetic poses, cross-track and speed errors decaying off them."""
    t, vessels, _, _ = synthetic.step(tick)
    records = {}
    for index, (vessel_id, record) in enumerate(vessels.items()):
        radius = synthetic.RADII[vessel_id]
        records[vessel_id] = {
            "x": record["x"], "y": record["y"], "psi": record["psi"],
            "e_cross": float(np.hypot(record["x"], record["y"]) - radius),
            "u_err": float(0.1 * (index + 1) * np.exp(-t / 10.0)),
        }
    xi = [record["xi"] for record in vessels.values()]
    return t, records, {"xi_spread": max(xi) - min(xi)}


@pytest.fixture(scope="module")
def los_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("plots") / "los.mcap"
    arguments = synthetic.writer_arguments(path)
    arguments.update(edges=(), vessel_fields=LOS_VESSEL_FIELDS, fleet_fields=LOS_FLEET_FIELDS)
    with RunLogWriter(**arguments) as writer:
        for tick in range(STEPS):
            synthetic.write_step(writer, tick, *los_step(tick))
    return load_run(path)


def colour(index: int) -> tuple[float, ...]:
    return to_rgba(f"C{index % 10}")


def same_colour(line, index: int) -> bool:
    return to_rgba(line.get_color()) == colour(index)


def legend_texts(axes) -> list[str]:
    legend = axes.get_legend()
    assert legend is not None, axes.get_ylabel()
    return [text.get_text() for text in legend.get_texts()]


def curves(axes) -> list:
    """The panel's drawn curves (lines through more than one point)."""
    return [line for line in axes.get_lines() if len(line.get_xdata()) > 1]


def assert_time_series_per_vessel(axes, log, values_of, label_of) -> None:
    """One line per vessel in its colour, against the log's time, holding exactly `values_of(vessel)`."""
    lines = curves(axes)
    assert len(lines) == len(log.vessel_ids)
    for index, (line, vessel_id) in enumerate(zip(lines, log.vessel_ids)):
        assert same_colour(line, index), (vessel_id, line.get_color())
        assert line.get_linestyle() == "-"
        assert np.array_equal(line.get_xdata(), log.t)
        assert np.array_equal(line.get_ydata(), values_of(vessel_id)), vessel_id
        assert line.get_label() == label_of(vessel_id)
    assert legend_texts(axes) == [label_of(vessel_id) for vessel_id in log.vessel_ids]


def assert_shared_time_axis(figure: Figure, log) -> None:
    top, *others = figure.axes
    for axes in others:
        assert top.get_shared_x_axes().joined(top, axes)
    assert figure.axes[-1].get_xlabel() == "time t [s]"
    assert figure.axes[-1].get_xlim() == (log.t[0], log.t[-1])


# -- trajectories -----------------------------------------------------------------------------


def test_trajectory_figure_shows_every_vessel_on_its_path(log):
    figure = draw_trajectories(log)
    assert isinstance(figure, Figure) and figure.canvas is not None
    (axes,) = figure.axes
    assert axes.get_title() == "Desired and actual trajectories"
    assert (axes.get_xlabel(), axes.get_ylabel()) == ("x [m]", "y [m]")
    assert axes.get_aspect() == 1.0  # equal axes: circles look round

    lines = curves(axes)
    solid = [line for line in lines if line.get_linestyle() == "-"]
    dashed = [line for line in lines if line.get_linestyle() == "--"]
    assert len(solid) == len(dashed) == len(log.vessel_ids) and len(lines) == 2 * len(log.vessel_ids)
    for index, vessel_id in enumerate(log.vessel_ids):
        x, y = log.vessels[vessel_id]["x"], log.vessels[vessel_id]["y"]
        (trajectory,) = [line for line in solid if same_colour(line, index)]
        assert np.array_equal(trajectory.get_xdata(), x) and np.array_equal(trajectory.get_ydata(), y)
        (path,) = [line for line in dashed if same_colour(line, index)]
        assert np.array_equal(path.get_xdata(), log.paths[vessel_id][:, 0])
        assert np.array_equal(path.get_ydata(), log.paths[vessel_id][:, 1])
        # start (circle) and end (square) marked in the vessel's colour
        marks = {
            line.get_marker(): (line.get_xdata()[0], line.get_ydata()[0])
            for line in axes.get_lines()
            if len(line.get_xdata()) == 1 and same_colour(line, index)
        }
        assert marks == {"o": (x[0], y[0]), "s": (x[-1], y[-1])}, vessel_id

    legend = axes.get_legend()
    texts = legend_texts(axes)
    assert texts == [f"vessel {v}" for v in log.vessel_ids] + ["desired path", "actual trajectory", "start", "end"]
    for index, handle in enumerate(legend.legend_handles[: len(log.vessel_ids)]):
        assert same_colour(handle, index)


def test_plot_trajectories_saves_the_drawn_figure(log, tmp_path):
    out = plot_trajectories(log, tmp_path / "figures" / "fig2_trajectories.png")
    assert out == tmp_path / "figures" / "fig2_trajectories.png"
    assert out.read_bytes()[:8] == PNG_MAGIC
    width, height = draw_trajectories(log).get_size_inches() * 150  # the saving dpi
    assert imread(out).shape[:2] == (round(height), round(width))


# -- CPF errors -------------------------------------------------------------------------------


def test_cpf_error_figure_shows_theta_zeta_and_z1(log):
    figure = draw_cpf_errors(log)
    theta_axes, zeta_axes, z1_axes = figure.axes
    assert theta_axes.get_title() == "Cooperation, along-path speed and path-following errors"
    assert [axes.get_ylabel() for axes in figure.axes] == [
        r"cooperation error $\theta$ [m]",
        r"speed error $\zeta_i$ [m/s]",
        r"path error $\|z_{1i}\|$ [m, rad]",
    ]
    assert_shared_time_axis(figure, log)

    theta = log.fleet["theta"]
    components = len(log.vessel_ids) - 1
    assert theta.shape == (len(log.t), components)
    lines = curves(theta_axes)
    assert len(lines) == components
    for k, line in enumerate(lines):
        assert same_colour(line, k)
        assert np.array_equal(line.get_xdata(), log.t)
        assert np.array_equal(line.get_ydata(), theta[:, k])
    assert legend_texts(theta_axes) == [rf"$\theta_{{{k + 1}}}$" for k in range(components)]

    assert_time_series_per_vessel(zeta_axes, log, lambda v: log.vessels[v]["zeta"], lambda v: rf"$\zeta$ of {v}")
    assert_time_series_per_vessel(
        z1_axes, log, lambda v: np.linalg.norm(log.vessels[v]["z1"], axis=1), lambda v: rf"$\|z_1\|$ of {v}"
    )


def test_plot_cpf_errors_saves_a_png(log, tmp_path):
    out = plot_cpf_errors(log, tmp_path / "fig3_errors.png")
    assert out == tmp_path / "fig3_errors.png"
    assert out.read_bytes()[:8] == PNG_MAGIC


# -- LOS errors -------------------------------------------------------------------------------


def test_los_error_figure_shows_cross_track_speed_and_spread(los_log):
    log = los_log
    figure = draw_los_errors(log)
    cross_axes, speed_axes, spread_axes = figure.axes
    assert cross_axes.get_title() == "Line-of-sight baseline: path errors and formation spread"
    assert [axes.get_ylabel() for axes in figure.axes] == [
        "cross-track error e [m]", "surge speed error [m/s]", "formation spread [m]",
    ]
    assert_shared_time_axis(figure, log)
    assert_time_series_per_vessel(cross_axes, log, lambda v: log.vessels[v]["e_cross"], lambda v: f"e of {v}")
    assert_time_series_per_vessel(speed_axes, log, lambda v: log.vessels[v]["u_err"], lambda v: f"$u_d - u_r$ of {v}")
    (spread,) = curves(spread_axes)
    assert np.array_equal(spread.get_xdata(), log.t)
    assert np.array_equal(spread.get_ydata(), log.fleet["xi_spread"].reshape(-1))
    assert legend_texts(spread_axes) == [r"$\max_i \xi_i - \min_i \xi_i$"]


def test_los_trajectories_use_the_same_figure(los_log):
    """The trajectory figure suits every controller: a LOS log draws the same lines."""
    (axes,) = draw_trajectories(los_log).axes
    assert len([line for line in curves(axes) if line.get_linestyle() == "-"]) == len(los_log.vessel_ids)
    assert legend_texts(axes)[: len(los_log.vessel_ids)] == [f"vessel {v}" for v in los_log.vessel_ids]


def test_plot_los_errors_saves_a_png(los_log, tmp_path):
    out = plot_los_errors(los_log, tmp_path / "los" / "errors.png")
    assert out == tmp_path / "los" / "errors.png"
    assert out.read_bytes()[:8] == PNG_MAGIC


# -- logs the figures cannot be drawn from ----------------------------------------------------


def test_a_log_without_the_error_fields_is_refused(tmp_path):
    path = tmp_path / "bare.mcap"
    arguments = synthetic.writer_arguments(path)
    arguments["vessel_fields"] = {"x": 1, "y": 1, "psi": 1}
    with RunLogWriter(**arguments) as writer:
        for tick in range(3):
            t, vessels, fleet, edges = synthetic.step(tick)
            poses = {vessel_id: {name: record[name] for name in ("x", "y", "psi")} for vessel_id, record in vessels.items()}
            synthetic.write_step(writer, tick, t, poses, fleet, edges)
    bare = load_run(path)
    (axes,) = draw_trajectories(bare).axes  # poses are all the trajectories need
    assert len(curves(axes)) == 2 * len(bare.vessel_ids)
    with pytest.raises(CosimError) as error:
        plot_cpf_errors(bare, tmp_path / "fig3.png")
    assert str(error.value) == f"{path}: run log has no vessel field 'zeta', needed for the error plot"
    with pytest.raises(CosimError) as error:
        plot_los_errors(bare, tmp_path / "los.png")
    assert str(error.value) == f"{path}: run log has no vessel field 'e_cross', needed for the error plot"
    assert not (tmp_path / "fig3.png").exists() and not (tmp_path / "los.png").exists()


def test_a_log_without_the_fleet_fields_is_refused(los_log, tmp_path):
    with pytest.raises(CosimError) as error:
        draw_cpf_errors(los_log)
    assert str(error.value) == f"{los_log.path}: run log has no fleet field 'theta', needed for the error plot"

    path = tmp_path / "no_spread.mcap"
    arguments = synthetic.writer_arguments(path)
    arguments.update(edges=(), vessel_fields=LOS_VESSEL_FIELDS, fleet_fields={"V_c": 1})
    with RunLogWriter(**arguments) as writer:
        t, vessels, _ = los_step(0)
        synthetic.write_step(writer, 0, t, vessels, {"V_c": 0.0})
    with pytest.raises(CosimError) as error:
        draw_los_errors(load_run(path))
    assert str(error.value) == f"{path}: run log has no fleet field 'xi_spread', needed for the error plot"


def test_an_empty_log_is_refused(tmp_path):
    path = tmp_path / "empty.mcap"
    with RunLogWriter(**synthetic.writer_arguments(path)):
        pass
    empty = load_run(path)
    for plot in (plot_trajectories, plot_cpf_errors, plot_los_errors):
        with pytest.raises(CosimError) as error:
            plot(empty, tmp_path / "figure.png")
        assert str(error.value) == f"{path}: run log holds no steps to plot"
    for draw in (draw_trajectories, draw_cpf_errors, draw_los_errors):
        with pytest.raises(CosimError) as error:
            draw(empty)
        assert str(error.value) == f"{path}: run log holds no steps to plot"
    assert not (tmp_path / "figure.png").exists()
