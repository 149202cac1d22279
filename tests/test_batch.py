"""Batches: sweep expansion, the pool and a Dask cluster giving one table, failures recorded,
workers running case after case and batch after batch (a binary that will not load, a worker
that dies), resume by content, exact messages for bad batch files, and the shipped batch files."""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import zipfile
from pathlib import Path

import pandas as pd
import pytest
from batch_workers import DIE, run_or_die
from rich.console import Console

from cosim.batch import cli as batch_cli
from cosim.batch.executors import WORKER_DIED, WorkerPool
from cosim.batch.loading import load_batch
from cosim.batch.results import TIMING_COLUMNS, case_log
from cosim.batch.runner import run_batch, select_cases
from cosim.batch.worker import OK, CaseTask
from cosim.config.loading import load_scenario
from cosim.errors import ConfigError
from cosim.fmu.build import ensure_fmu
from cosim.locations import CONFIGS
from cosim.run import run_scenario

PAPER = CONFIGS / "paper.yaml"
QUIET = Console(quiet=True)


def write_batch(folder: Path, body: str, name: str = "batch.yaml") -> Path:
    """A batch file in `folder` whose base is the paper's example, named relative to it."""
    base = os.path.relpath(PAPER, folder)
    path = folder / name
    path.write_text(body.replace("PAPER", base))
    return path


SMALL = """
name: small
base: PAPER
set: {time.duration: 2.0}
sweep:
  grid: {controller.gains.K2: [150.0, 250.0]}
  random: {count: 2, seed: 4, axes: {controller.gains.E: {loguniform: [0.05, 0.5]}}}
"""


def comparable(table: pd.DataFrame) -> pd.DataFrame:
    return table.drop(columns=list(TIMING_COLUMNS))


@pytest.fixture(scope="module")
def dask_cluster():
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        yield cluster


def test_pool_and_dask_cluster_write_identical_tables(tmp_path: Path, dask_cluster) -> None:
    batch = load_batch(write_batch(tmp_path, SMALL))
    pool = run_batch(batch, output=tmp_path / "pool", workers=2, console=QUIET)
    dask = run_batch(batch, output=tmp_path / "dask", scheduler=dask_cluster.scheduler_address, console=QUIET)

    assert pool.failed == dask.failed == []
    table = pool.table
    assert list(table["case"]) == [0, 1, 2, 3]
    assert list(table.columns[:6]) == ["case", "case_id", "controller.gains.K2", "controller.gains.E", "status", "error"]
    assert list(table["controller.gains.K2"]) == [150.0, 150.0, 250.0, 250.0]
    assert list(table["status"]) == ["ok"] * 4
    pd.testing.assert_frame_equal(comparable(pool.table), comparable(dask.table))
    for output in (tmp_path / "pool", tmp_path / "dask"):  # what is on disk is the same table
        pd.testing.assert_frame_equal(comparable(pd.read_parquet(output / "results.parquet")), comparable(table))
        from_csv = pd.read_csv(output / "results.csv", keep_default_na=False, na_values=[""])
        assert from_csv["time_to_converge"].isna().all() and (from_csv["z1_final_max"] == table["z1_final_max"]).all()

    # The table holds exactly what a direct run of the case gives.
    case = batch.cases[3]
    direct = run_scenario(load_scenario(case.scenario_file, case.overrides), log_path=tmp_path / "direct.mcap", figures=False)
    row = table.iloc[3]
    for name, value in direct.metrics.items():
        assert row[name] == value or (math.isnan(value) and math.isnan(row[name])), name
    assert row["vessels"] == 3 and row["ticks"] == 21
    assert case_log(tmp_path / "pool", case.case_id).is_file()
    assert sorted(p.name for p in pool.plots) == [
        "axis-controller.gains.E.png", "axis-controller.gains.K2.png",
    ]


def test_a_failing_case_is_recorded_and_the_others_run(tmp_path: Path) -> None:
    junk = tmp_path / "junk.fmu"
    junk.write_text("not a zip archive")
    path = write_batch(tmp_path, f"""
name: failing
base: PAPER
set: {{time.duration: 2.0}}
sweep:
  zip:
    vessels.1.fmu.path: ["builtin:vessel3dof", "{junk}", "builtin:vessel3dof"]
    controller.gains.K2: [200.0, 200.0, -5.0]
""")
    result = run_batch(load_batch(path), output=tmp_path / "out", workers=1, console=QUIET)
    table = result.table
    assert list(table["status"]) == ["ok", "failed", "failed"]
    assert list(table["error"]) == [
        "",
        f"{junk}: not an FMU (not a zip archive)",
        f"{PAPER}: --set controller.gains.K2=-5.0: controller.gains.K2: expected a positive number or a list of 3, got -5.0",
    ]
    assert sorted(result.failed) == sorted(table["case_id"][1:])
    assert math.isfinite(table["z1_final_max"][0]) and table[["z1_final_max"]].iloc[1:].isna().all().all()
    assert [None if pd.isna(n) else n for n in table["vessels"]] == [3, 3, None]  # case 2 never loaded
    assert sorted(p.name for p in result.plots) == ["axis-controller.gains.K2.png", "axis-vessels.1.fmu.path.png"]


@pytest.fixture(scope="module")
def one_worker():
    """One worker process kept for several batches, as a script running batch after batch would."""
    with WorkerPool(1) as pool:
        yield pool


def garbage_binary_fmu(path: Path) -> Path:
    """The project's FMI 2 vessel FMU with its description intact and its platform binary junk:
    it unpacks and reads, and its binary will not load."""
    with zipfile.ZipFile(ensure_fmu("vessel3dof", 2)) as good, zipfile.ZipFile(path, "w") as bad:
        for name in good.namelist():
            bad.writestr(name, b"\x7fELF garbage" if name.endswith(".so") else good.read(name))
    return path


def workers_of(output: Path, case_ids) -> list[str]:
    """The process each case ran in, from its record."""
    return [json.loads((output / "cases" / f"{case_id}.json").read_text())["worker"] for case_id in case_ids]


def test_a_binary_that_will_not_load_leaves_its_worker_running_the_next_cases(tmp_path: Path, one_worker) -> None:
    bad = garbage_binary_fmu(tmp_path / "garbage.fmu")
    batch = load_batch(write_batch(tmp_path, f"""
name: isolation
base: PAPER
set: {{time.duration: 2.0}}
sweep:
  zip:
    vessels.1.fmu.path: ["builtin:vessel3dof", "{bad}", "builtin:vessel3dof", "builtin:vessel3dof"]
    seed: [1, 2, 3, 4]
"""))
    result = run_batch(batch, output=tmp_path / "out", pool=one_worker, plots=False, console=QUIET)
    table = result.table
    assert list(table["status"]) == ["ok", "failed", "ok", "ok"]
    assert table["error"][1].startswith(f"{bad}: cannot load its binary: "), table["error"][1]
    assert len(set(workers_of(tmp_path / "out", table["case_id"]))) == 1  # all four, one after another

    # the cases after the failure are what they are on a worker of their own
    alone = run_batch(batch, output=tmp_path / "alone", cases=[2, 3], workers=1, plots=False, console=QUIET)
    assert set(workers_of(tmp_path / "alone", alone.table["case_id"])).isdisjoint(workers_of(tmp_path / "out", table["case_id"]))
    pd.testing.assert_frame_equal(comparable(alone.table), comparable(table.iloc[2:].reset_index(drop=True)))


def test_a_pool_serves_batch_after_batch_each_where_it_was_started(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, one_worker
) -> None:
    """A relative plant path given with --set names a file of the working directory the batch
    was started in, not the one the pool's workers were started in."""
    for folder, plant in (("good", ensure_fmu("vessel3dof", 2).read_bytes()), ("junk", b"not an FMU")):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "plant.fmu").write_bytes(plant)
    batch_file = write_batch(tmp_path, "name: where\nbase: PAPER\nset: {time.duration: 1.0}\nsweep: {grid: {seed: [1, 2]}}\n")
    tables = []
    for folder in ("good", "junk", "good"):
        monkeypatch.chdir(tmp_path / folder)
        batch = load_batch(batch_file, ["vessels.2.fmu.path=plant.fmu"])
        output = tmp_path / f"out-{len(tables)}"
        tables.append(run_batch(batch, output=output, pool=one_worker, plots=False, console=QUIET).table)
    assert [list(table["status"]) for table in tables] == [["ok", "ok"], ["failed", "failed"], ["ok", "ok"]]
    assert tables[1]["error"][0] == f"{tmp_path / 'junk' / 'plant.fmu'}: not an FMU (not a zip archive)"
    pd.testing.assert_frame_equal(comparable(tables[0]), comparable(tables[2]))
    workers = {worker for index, table in enumerate(tables) for worker in workers_of(tmp_path / f"out-{index}", table["case_id"])}
    assert len(workers) == 1


def test_a_worker_that_dies_is_named_and_replaced(tmp_path: Path) -> None:
    tasks = [
        CaseTask(case_id, str(PAPER), ("time.duration=1.0", f"seed={seed}"), str(tmp_path / f"{case_id}.mcap"))
        for seed, case_id in enumerate(["first", DIE, "after"])
    ]
    with WorkerPool(1) as pool:
        outcomes = {outcome.case_id: outcome for outcome in pool.run(tasks, run_or_die)}
        again = list(pool.run(tasks[2:], run_or_die))  # the pool goes on serving
    assert {case_id: outcome.status for case_id, outcome in outcomes.items()} == {"first": OK, DIE: "failed", "after": OK}
    assert outcomes[DIE].error == WORKER_DIED
    assert outcomes["first"].worker != outcomes["after"].worker == again[0].worker
    assert json.dumps(again[0].metrics) == json.dumps(outcomes["after"].metrics)  # nan as nan


def _batch_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosim")
    batch_cli.register(parser.add_subparsers(dest="verb", required=True))
    return parser


def test_resume_skips_finished_cases_and_reruns_failed_ones(tmp_path: Path, capsys) -> None:
    plant = tmp_path / "plant.fmu"
    plant.write_text("not yet an FMU")
    body = """
name: resume
base: PAPER
set: {time.duration: 2.0, vessels.2.fmu.path: PLANT}
sweep:
  grid: {controller.gains.D: [0.01, 0.02]}
""".replace("PLANT", str(plant))
    path = write_batch(tmp_path, body)
    out = tmp_path / "out"
    argv = ["batch", str(path), "--workers", "1", "--output", str(out), "--no-plots"]

    args = _batch_parser().parse_args(argv)
    assert args.handler(args) == 1  # cases failed: the plant file is not an FMU
    first = pd.read_parquet(out / "results.parquet")
    assert list(first["status"]) == ["failed", "failed"]

    shutil.copyfile(ensure_fmu("vessel3dof", 2), plant)  # the fix: failed cases run again
    args = _batch_parser().parse_args([*argv, "--cases", "1"])
    assert args.handler(args) == 0
    second = pd.read_parquet(out / "results.parquet")
    assert list(second["status"]) == ["failed", "ok"]
    log = case_log(out, second["case_id"][1])
    stamp = log.stat().st_mtime_ns
    capsys.readouterr()

    path.write_text(path.read_text().replace("[0.01, 0.02]", "[0.01, 0.02, 0.04]"))
    args = _batch_parser().parse_args(argv)
    assert args.handler(args) == 0
    third = pd.read_parquet(out / "results.parquet")
    assert list(third["status"]) == ["ok", "ok", "ok"]
    assert log.stat().st_mtime_ns == stamp  # finished, so not run again
    assert list(third["case_id"][:2]) == list(second["case_id"])  # ids follow content, not position
    assert third.loc[1].drop("wall_time").equals(second.loc[1].drop("wall_time"))
    printed = capsys.readouterr().err
    assert f"case 1 ({second['case_id'][1]}) skipped: finished before" in printed
    assert "2 ran ok, 0 failed, 1 skipped" in printed


def test_random_draws_are_reproducible_and_independent_per_axis(tmp_path: Path) -> None:
    two_axes = """
name: draws
base: PAPER
set: {graph.edges: null}
sweep:
  random:
    count: 5
    seed: SEED
    axes:
      controller.gains.E: {loguniform: [0.01, 1.0]}
      controller.gains.B: {uniform: [0.5, 2.0]}
      graph.topology: {choice: [line, star]}
"""
    def draws(body: str, seed: int) -> list[dict]:
        return [dict(c.params) for c in load_batch(write_batch(tmp_path, body.replace("SEED", str(seed)))).cases]

    first, again, other = draws(two_axes, 3), draws(two_axes, 3), draws(two_axes, 4)
    assert first == again and first != other
    assert all(0.01 <= d["controller.gains.E"] <= 1.0 and 0.5 <= d["controller.gains.B"] <= 2.0 for d in first)
    assert {d["graph.topology"] for d in first} <= {"line", "star"}
    without_b = draws(two_axes.replace("      controller.gains.B: {uniform: [0.5, 2.0]}\n", ""), 3)
    assert [d["controller.gains.E"] for d in without_b] == [d["controller.gains.E"] for d in first]
    # A drawn value reaches the scenario with every digit.
    case = load_batch(write_batch(tmp_path, two_axes.replace("SEED", "3"))).cases[2]
    gains = load_scenario(case.scenario_file, case.overrides).controller.gains
    assert case.params["controller.gains.E"] == gains.E and case.params["controller.gains.B"] == gains.B


def test_sweep_blocks_combine_as_a_product_in_order(tmp_path: Path) -> None:
    batch = load_batch(write_batch(tmp_path, """
name: product
base: PAPER
set: {time.duration: 10}
sweep:
  grid: {controller.gains.K2: [100, 200], controller.gains.K1: [0.03, 0.04]}
  zip: {controller.gains.E: [0.1, 0.2], controller.gains.B: [1.0, 2.0]}
"""), ["seed=5"])
    assert [tuple(c.params.values()) for c in batch.cases[:3]] == [
        (100, 0.03, 0.1, 1.0), (100, 0.03, 0.2, 2.0), (100, 0.04, 0.1, 1.0),
    ]
    assert len(batch.cases) == 8
    assert batch.cases[1].overrides == (
        "time.duration=10", "seed=5", "controller.gains.K2=100", "controller.gains.K1=0.03",
        "controller.gains.E=0.2", "controller.gains.B=2.0",
    )
    assert select_cases(batch, "0:2,7") == [0, 1, 7]
    with pytest.raises(ConfigError) as error:
        select_cases(batch, "0,8")
    assert str(error.value) == "--cases 0,8: expected case indices 0..7 or slices like 0:4, got '8'"


BAD_BATCHES = [
    ("sweep:\n  zip: {controller.gains.E: [0.1, 0.2], controller.gains.B: [1, 2, 3]}",
     "sweep.zip: expected lists of one length, got controller.gains.E: 2, controller.gains.B: 3"),
    ("sweeps: {}", "sweeps: unknown key (did you mean 'sweep'?)"),
    ("sweep:\n  grid: {controller.gains.K2: []}",
     "sweep.grid.controller.gains.K2: expected a non-empty list of values, got []"),
    ("sweep:\n  grid: {'controller..K2': [1]}",
     ("sweep.grid.controller..K2: expected an axis key: 'base' or a dotted scenario key like"
      " controller.gains.E, got 'controller..K2'")),
    ("sweep:\n  grid: {controller.gains.E: [0.1]}\n  zip: {controller.gains.E: [0.2]}",
     "sweep.zip.controller.gains.E: axis already swept in sweep.grid"),
    ("sweep:\n  grid: {controller.gains.K2: [100.0, 100.0]}",
     "sweep: cases 0 and 1 are the same run (same base scenario and overrides)"),
    ("sweep:\n  random: {count: 2, seed: 1, axes: {controller.gains.E: {uniform: [0, 1], choice: [1]}}}",
     "sweep.random.axes.controller.gains.E: give exactly one of 'uniform', 'loguniform' or 'choice'"),
    ("sweep:\n  random: {count: 2, seed: 1, axes: {controller.gains.E: {loguniform: [0.0, 1.0]}}}",
     "sweep.random.axes.controller.gains.E.loguniform: expected low > 0, got [0.0, 1.0]"),
    ("sweep:\n  random: {count: 2, axes: {controller.gains.E: {uniform: [0.0, 1.0]}}}",
     "sweep.random.seed: required key is missing"),
    ("sweep:\n  grid: {time.duration: [1.0, .nan]}",
     "sweep.grid.time.duration[1]: expected a finite number, text, list or mapping, got .nan"),
    ("sweep:\n  grid: {base: [PAPER]}", "base: give either 'base' or a 'base' sweep axis, not both"),
    ("output: 'runs/{nam}'", "output: expected a folder name with the placeholder {name}, got 'runs/{nam}'"),
    ("workers: 0", "workers: expected a number >= 1, got 0"),
]


@pytest.mark.parametrize("body, message", BAD_BATCHES, ids=[m.split(":")[0] for _, m in BAD_BATCHES])
def test_bad_batch_files_name_the_key(tmp_path: Path, monkeypatch, body: str, message: str) -> None:
    monkeypatch.chdir(tmp_path)
    write_batch(tmp_path, f"name: bad\nbase: PAPER\n{body}\n")
    with pytest.raises(ConfigError) as error:
        load_batch("batch.yaml")
    assert str(error.value) == f"batch.yaml: {message}"


def test_missing_base_files_are_named_as_the_user_wrote_them(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "batches").mkdir()
    write_batch(tmp_path / "batches", "name: bad\nsweep:\n  grid: {base: [PAPER, ../nope.yaml]}\n")
    with pytest.raises(ConfigError) as error:
        load_batch("batches/batch.yaml")
    assert str(error.value) == "batches/batch.yaml: sweep.grid.base[1]: file not found: nope.yaml"
    write_batch(tmp_path / "batches", "name: bad\nsweep:\n  grid: {controller.gains.K2: [1]}\n")
    with pytest.raises(ConfigError) as error:
        load_batch("batches/batch.yaml", ["time.duration"])
    assert str(error.value) == "batches/batch.yaml: base: required key is missing (or sweep a 'base' axis of scenario files)"
    write_batch(tmp_path / "batches", "name: bad\nbase: PAPER\n")
    with pytest.raises(ConfigError) as error:
        load_batch("batches/batch.yaml", ["time.duration"])
    assert str(error.value) == "batches/batch.yaml: --set time.duration: expected KEY=VALUE, e.g. time.duration=5"


@pytest.mark.parametrize(
    "file, count, chosen, vessels, plots",
    [
        ("current_sweep", 24, [5, 22], [3, 3], ["axis-current.direction_deg.png", "axis-current.speed.png",
                                                 "heatmap-current.speed-current.direction_deg.png"]),
        ("cooperation_gains", 20, [0, 19], [3, 3], None),
        ("fleet_topology", 12, [0, 11], [3, 8], ["axis-base.png", "axis-graph.topology.png",
                                                 "heatmap-base-graph.topology.png"]),
        ("link_loss", 60, [0, 59], [3, 8], None),
        ("link_burst", 36, [0, 35], [3, 8], None),
        # 5 ticks of delay (event, predict); case 69 (the ring, 4 s + jitter, hold) fails by design
        ("link_delay", 72, [8, 43], [3, 8], None),
        ("link_event", 56, [4, 55], [3, 8], None),
    ],
)
def test_shipped_batches_load_and_a_slice_of_each_runs(
    tmp_path: Path, file: str, count: int, chosen: list[int], vessels: list[int], plots: list[str] | None
) -> None:
    batch = load_batch(CONFIGS / "batches" / f"{file}.yaml", ["time.duration=2"])
    assert len(batch.cases) == count
    result = run_batch(batch, output=tmp_path, cases=chosen, workers=1, plots=plots is not None, console=QUIET)
    assert list(result.table["case"]) == chosen
    assert list(result.table["status"]) == ["ok", "ok"], list(result.table["error"])
    assert list(result.table["vessels"]) == vessels
    assert sorted(path.name for path in result.plots) == (plots or [])
