"""What a batch keeps on disk: one record per finished case, and the results table.

The record (``cases/<case_id>.json``, beside the case's MCAP log) is written the moment a
case finishes, so a batch killed halfway resumes from everything it finished. The table is
a view of the records of the batch's cases, rewritten as cases finish (at most once a second,
and when the batch ends): one row per case in case order, whatever order the cases finished in.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import pandas as pd

from cosim.batch.cases import Case
from cosim.batch.worker import CaseOutcome

CASES_FOLDER = "cases"
TABLE_STEM = "results"
#: Columns that depend on the machine and its load, not on the case: left out when
#: comparing tables of the same batch run in different places.
TIMING_COLUMNS = ("wall_time",)


def case_log(output: Path, case_id: str) -> Path:
    return output / CASES_FOLDER / f"{case_id}.mcap"


def _record_file(output: Path, case_id: str) -> Path:
    return output / CASES_FOLDER / f"{case_id}.json"


def _replace_atomically(target: Path, write) -> None:
    """Write through a temporary file beside `target`, so readers never see half a file."""
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    write(temporary)
    os.replace(temporary, target)


def write_record(output: Path, case: Case, outcome: CaseOutcome) -> None:
    record = {"scenario_file": str(case.scenario_file), "overrides": list(case.overrides), **asdict(outcome)}
    text = json.dumps(record, indent=1)  # NaN is written as NaN and read back as nan
    _replace_atomically(_record_file(output, case.case_id), lambda path: path.write_text(text))


def read_record(output: Path, case_id: str) -> CaseOutcome | None:
    """The recorded outcome of a case, or None if it never finished (or its record is unreadable)."""
    try:
        record = json.loads(_record_file(output, case_id).read_text())
        # a field added since the record was written takes its default
        return CaseOutcome(**{name: record[name] for name in CaseOutcome.__dataclass_fields__ if name in record})
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _cell(value: Any) -> Any:
    """A parameter value as a table cell: scalars as they are, lists and mappings as JSON."""
    return json.dumps(value) if isinstance(value, (list, dict)) else value


def _metric_columns(outcomes: Iterable[CaseOutcome]) -> list[str]:
    """Fleet-wide metrics first, then per-vessel ones, each in first-seen order."""
    seen: dict[str, None] = {}
    for outcome in outcomes:
        seen.update(dict.fromkeys(outcome.metrics))
    return [name for name in seen if "." not in name] + [name for name in seen if "." in name]


def results_table(cases: Sequence[Case], axes: Sequence[str], outcomes: Mapping[str, CaseOutcome]) -> pd.DataFrame:
    """case, case_id, one column per axis, status, error, vessels, wall_time, metrics."""
    rows = [(case, outcomes[case.case_id]) for case in cases if case.case_id in outcomes]
    metrics = _metric_columns(outcome for _, outcome in rows)
    records = []
    for case, outcome in rows:
        row: dict[str, Any] = {"case": case.index, "case_id": case.case_id}
        row.update({axis: _cell(case.params[axis]) for axis in axes})
        row.update(status=outcome.status, error=outcome.error, vessels=outcome.vessels, wall_time=outcome.wall_time)
        row.update({name: outcome.metrics.get(name, math.nan) for name in metrics})
        records.append(row)
    columns = ["case", "case_id", *axes, "status", "error", "vessels", "wall_time", *metrics]
    table = pd.DataFrame.from_records(records, columns=columns)
    table["vessels"] = table["vessels"].astype("Int64")
    for axis in axes:
        kinds = {type(_cell(case.params[axis])) for case, _ in rows}
        if len(kinds) > 1 and not kinds <= {int, float}:  # Parquet needs one type per column
            table[axis] = table[axis].map(str)
    for name in ["wall_time", *metrics]:
        table[name] = table[name].astype(float)
    return table


def write_table(table: pd.DataFrame, output: Path) -> tuple[Path, Path]:
    csv, parquet = output / f"{TABLE_STEM}.csv", output / f"{TABLE_STEM}.parquet"
    _replace_atomically(csv, lambda path: table.to_csv(path, index=False))
    _replace_atomically(parquet, lambda path: table.to_parquet(path, index=False, engine="pyarrow"))
    return csv, parquet
