"""``DIR/results.csv``: the resumable results table of a sweep, one row per point, appended as runs finish.

Cells are plain text: numbers as ``repr`` (they read back exactly), ``nan``
for an undefined metric, lists as JSON, an empty cell for not applicable.
"""
from __future__ import annotations

import csv
import io
import json
import os
import pathlib
from typing import Iterable, Sequence

from pamtwin.campaigns.spec import METRIC_KEYS, SweepSpec
from pamtwin.config import parse_scalar

TABLE = "results.csv"
STATUSES = ("complete", "diverged", "failed")
HEAD_COLUMNS = ["run_id", "point", "study", "status", "error", "controller_type"]
TAIL_COLUMNS = [*METRIC_KEYS, "n_steps", "samples", "t_end_s", "duration_s", "final_angle_deg",
                "final_p1_bar_gauge", "final_p2_bar_gauge", "max_abs_angle_deg", "hit_stop", "wall_s", "sim_wall_s",
                "real_time_factor", "scenario", "worker_pid", "finished_utc", "log"]
NUMERIC = set(METRIC_KEYS) | {"n_steps", "samples", "t_end_s", "duration_s", "final_angle_deg", "final_p1_bar_gauge",
                              "final_p2_bar_gauge", "max_abs_angle_deg", "wall_s", "sim_wall_s", "real_time_factor",
                              "point", "worker_pid"}
#: The columns of a robot sweep's table after its robot's metrics (``pamtwin.robot.run.metric_keys``).
ROBOT_TAIL_COLUMNS = ["samples", "t_end_s", "duration_s", "wall_s", "sim_wall_s", "real_time_factor", "scenario",
                      "worker_pid", "finished_utc", "log"]
TEXT = {"run_id", "status", "error", "study", "controller_type", "scenario", "log", "finished_utc"}


def columns_for(spec: SweepSpec) -> list[str]:
    """The table's columns: the fixed head, one per swept key, then the results (a robot's: its metrics)."""
    if spec.robot is None:
        return HEAD_COLUMNS + spec.swept_keys() + TAIL_COLUMNS
    return HEAD_COLUMNS + spec.swept_keys() + robot_metric_columns(spec.robot) + ROBOT_TAIL_COLUMNS


def robot_metric_columns(robot: str) -> list[str]:
    """A robot's metric columns, known before any run: per joint ``<joint>.max_abs_error_deg`` and
    ``<joint>.rms_error_deg``, then its task metrics (the Delta's)."""
    from pamtwin.robot import load_robot
    from pamtwin.robot.run import metric_keys   # the robot stage (MuJoCo): only for a robot's sweep
    return metric_keys(load_robot(robot))


def format_cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, str):
        return v
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, int):
        return str(v)
    return json.dumps(v)


def parse_cell(col: str, s: str):
    """A table cell back as a value: numbers as float, empty as None, text as text."""
    if s == "" or s is None:
        return None
    if col in NUMERIC:
        try:
            return float(s)
        except ValueError:
            return s
    if col in TEXT:
        return s
    v = parse_scalar(s)
    if isinstance(v, list):     # a list cell is JSON (format_cell): read back NaN as a number too
        try:
            return json.loads(s)
        except ValueError:
            return v
    return v


class ResultsTable:
    """``DIR/results.csv``: one row per sweep point, appended (and flushed to disk) as each run finishes.

    A half-written last line (an interrupted write) is dropped on opening; a
    point written twice (``--retry-failed``) counts by its last row.
    """

    def __init__(self, path: pathlib.Path, columns: Sequence[str]):
        self.path = pathlib.Path(path)
        self.columns = list(columns)

    def read(self) -> list[dict]:
        """Rows as raw strings (complete lines only)."""
        if not self.path.exists():
            return []
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            data = data[:data.rfind(b"\n") + 1]
        rows = []
        reader = csv.DictReader(io.StringIO(data.decode("utf-8", "replace"), newline=""))
        for r in reader:
            if None in r or any(v is None for v in r.values()) or r.get("status") not in STATUSES:
                continue   # malformed or partial
            rows.append(r)
        return rows

    def open(self) -> None:
        """Create the file with its header, or repair/extend an existing one to this sweep's columns."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if not self.path.exists() or self.path.stat().st_size == 0:
            self._rewrite([])
            return
        data = self.path.read_bytes()
        header = next(csv.reader(io.StringIO(data.split(b"\n", 1)[0].decode("utf-8", "replace"))), [])
        if header != self.columns or not data.endswith(b"\n"):
            rows = self.read()
            extra = [c for c in header if c not in self.columns]
            self.columns += extra
            self._rewrite(rows)

    def _rewrite(self, rows: list[dict]) -> None:
        tmp = self.path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, self.columns, extrasaction="ignore")
            w.writeheader()
            for r in rows:
                w.writerow({c: r.get(c, "") for c in self.columns})
        os.replace(tmp, self.path)

    def append(self, rows: Iterable[dict]) -> None:
        with open(self.path, "a", newline="") as f:
            w = csv.DictWriter(f, self.columns, extrasaction="ignore")
            for r in rows:
                w.writerow({c: format_cell(r.get(c)) for c in self.columns})
            f.flush()
            os.fsync(f.fileno())


def load_results(path: str | pathlib.Path) -> list[dict]:
    """``results.csv`` as a list of dicts of typed values (numbers as float, empty as None)."""
    t = ResultsTable(pathlib.Path(path), [])
    return [{k: parse_cell(k, v) for k, v in r.items()} for r in t.read()]
