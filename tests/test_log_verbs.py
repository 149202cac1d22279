"""The verbs that read a run log, `cosim summarize LOG` and `cosim plot LOG`: a short paper
run and a short LOS run, read back through the command line."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
from rich.console import Console

from cosim import run_cli
from cosim.cli import main
from cosim.config.loading import load_scenario
from cosim.locations import CONFIGS
from cosim.log.reader import load_run
from cosim.run import run_scenario

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("paper")
    scenario = load_scenario(CONFIGS / "paper.yaml", ["time.duration=20"])
    return run_scenario(scenario, run_id="verbs-paper", log_path=folder / "paper.mcap", figures=False)


@pytest.fixture(scope="module")
def los_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("los")
    scenario = load_scenario(CONFIGS / "los_baseline.yaml", ["time.duration=20"])
    assert scenario.controller.type == "los"
    return run_scenario(scenario, run_id="verbs-los", log_path=folder / "los.mcap", figures=False)


@pytest.fixture
def wide_console(monkeypatch):
    """The verbs' console, on stderr as always, wide enough that no table cell, note or file
    name wraps (rich wraps at the terminal's width, 80 columns when there is none)."""
    monkeypatch.setattr(run_cli, "console", Console(stderr=True, width=1000, color_system=None))


def table_rows(text: str) -> dict[str, list[str]]:
    """First cell -> every cell, of each body row of a rich table."""
    rows = {}
    for line in text.splitlines():
        if line.startswith("│"):
            cells = [cell.strip() for cell in line.strip("│").split("│")]
            rows[cells[0]] = cells
    return rows


def table_header(text: str) -> list[str]:
    line = next(line for line in text.splitlines() if line.startswith("┃"))
    return [cell.strip() for cell in line.strip("┃").split("┃")]


def summarize(log: Path, capsys) -> str:
    capsys.readouterr()
    assert main(["summarize", str(log)]) == 0
    captured = capsys.readouterr()
    assert captured.out == ""
    return captured.err


def plot(log: Path, out: Path, capsys) -> list[str]:
    capsys.readouterr()
    assert main(["plot", str(log), "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.out == ""
    return captured.err.splitlines()


def assert_pngs(out: Path, stem: str, printed: list[str]) -> None:
    figures = [out / f"{stem}-trajectories.png", out / f"{stem}-errors.png"]
    assert printed == [f"figure: {figure}" for figure in figures]
    for figure in figures:
        assert figure.read_bytes()[:8] == PNG_MAGIC, figure
    assert sorted(out.glob("*.png")) == sorted(figures)


# -- the paper's controller ----------------------------------------------------------------


def test_summarize_prints_the_runs_metrics_per_vessel(paper_run, capsys, wide_console):
    text = summarize(paper_run.log_path, capsys)
    m = paper_run.metrics
    ids = paper_run.log.vessel_ids
    assert ids == ["v1", "v2", "v3"]
    assert "paper-section7 at t = 20.0 s" in text
    assert table_header(text) == ["vessel", "|z1| final (m)", "|z1| peak (m)", "zeta final (m/s)", "u_c hat", "v_c hat"]
    assert table_rows(text) == {
        v: [
            v, f"{m[f'{v}.z1_final']:.4f}", f"{m[f'{v}.z1_peak']:.2f}", f"{m[f'{v}.zeta_final']:+.5f}",
            f"{m[f'{v}.u_c_hat']:+.4f}", f"{m[f'{v}.v_c_hat']:+.4f}",
        ]
        for v in ids
    }
    assert math.isnan(m["time_to_converge"])  # 20 s is far too short to converge
    assert f"|theta| final {m['theta_final']:.4f} (peak {m['theta_peak']:.2f});  never converged" in text.splitlines()
    assert "killed run" not in text


def test_plot_writes_the_trajectory_and_error_figures(paper_run, tmp_path, capsys, wide_console):
    out = tmp_path / "figures"
    assert_pngs(out, "paper", plot(paper_run.log_path, out, capsys))


def test_plot_defaults_to_the_folder_of_the_log(paper_run, tmp_path, capsys, wide_console):
    log = tmp_path / "copy.mcap"
    log.write_bytes(paper_run.log_path.read_bytes())
    assert_pngs(tmp_path, "copy", plot(log, tmp_path, capsys))
    capsys.readouterr()
    assert main(["plot", str(log)]) == 0  # no --out: beside the log, the same files again
    assert capsys.readouterr().err.splitlines() == [
        f"figure: {tmp_path / 'copy-trajectories.png'}", f"figure: {tmp_path / 'copy-errors.png'}",
    ]


def test_summarize_of_a_killed_run_says_so(paper_run, tmp_path, capsys, wide_console):
    """A log without its footer (cut after a few chunks) is summarised from what it kept."""
    data = paper_run.log_path.read_bytes()
    cut = tmp_path / "killed.mcap"
    cut.write_bytes(data[: len(data) // 2])
    kept = load_run(cut)
    assert not kept.complete and 0 < len(kept.ticks) < paper_run.ticks
    text = summarize(cut, capsys)
    assert set(table_rows(text)) == set(paper_run.log.vessel_ids)
    assert f" at t = {kept.t[-1]:.1f} s" in text
    assert text.splitlines()[-1] == "log has no footer (killed run): recovered by linear scan"


# -- the LOS baseline ----------------------------------------------------------------------


def test_los_summarize_prints_its_own_table(los_run, capsys, wide_console):
    text = summarize(los_run.log_path, capsys)
    m = los_run.metrics
    ids = los_run.log.vessel_ids
    assert ids == ["v1", "v2", "v3"]
    assert "los-baseline at t = 20.0 s" in text
    assert table_header(text) == ["vessel", "|e| final (m)", "|e| peak (m)", "speed error final (m/s)"]
    assert table_rows(text) == {
        v: [v, f"{m[f'{v}.cross_track_final']:.4f}", f"{m[f'{v}.cross_track_peak']:.2f}", f"{m[f'{v}.speed_error_final']:+.5f}"]
        for v in ids
    }
    assert math.isnan(m["time_to_converge"])  # 20 s: still closing in on the circles
    assert (
        f"formation spread max xi - min xi: final {m['xi_spread_final']:.2f} m (peak {m['xi_spread_peak']:.2f} m),"
        " nothing holds it;  never settled"
    ) in text.splitlines()


def test_los_plot_writes_its_figures(los_run, tmp_path, capsys, wide_console):
    assert_pngs(tmp_path, "los", plot(los_run.log_path, tmp_path, capsys))


# -- bad input -----------------------------------------------------------------------------


def run_cosim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "cosim", *args], cwd=REPO, capture_output=True, text=True, timeout=120,
    )


@pytest.mark.parametrize("verb", ["summarize", "plot"])
def test_a_file_that_is_not_mcap_is_one_line_naming_it(tmp_path, verb):
    notes = tmp_path / "notes.mcap"
    notes.write_text("not a log\n")
    result = run_cosim(verb, str(notes))
    assert result.returncode == 2
    assert result.stdout == ""
    assert result.stderr == f"cosim: error: {notes}: not an MCAP file (wrong magic bytes)\n"
    assert not list(tmp_path.glob("*.png"))


def test_a_missing_log_is_one_line_naming_it(tmp_path, capsys):
    missing = tmp_path / "missing.mcap"
    assert main(["summarize", str(missing)]) == 2
    captured = capsys.readouterr()
    assert captured.err == f"cosim: error: {missing}: no such run log\n"
