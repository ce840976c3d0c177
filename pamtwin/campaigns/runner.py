"""Running a sweep on Dask: the missing points of its plan, each result appended to the table at once.

Runs go to ``dask.distributed``: a loopback-only local cluster of processes,
one thread each, or an existing scheduler (``--scheduler ADDRESS``).  Dask
is imported only when there is something to run, so that a finished sweep
(and this module) needs no Dask; the figures and the report come last,
from the table's rows.
"""
from __future__ import annotations

import csv
import dataclasses
import inspect
import json
import logging
import os
import pathlib
import signal
import time

from pamtwin.campaigns.plan import PlanEntry, make_plan, point_key
from pamtwin.campaigns.plots import summary_plots
from pamtwin.campaigns.report import write_report
from pamtwin.campaigns.spec import SweepError, SweepSpec, check_count, load_sweep
from pamtwin.campaigns.table import (HEAD_COLUMNS, STATUSES, TABLE, ResultsTable, columns_for, load_results, parse_cell,
                                    robot_metric_columns)
from pamtwin.campaigns.worker import PointResult, run_point, run_points, warm
from pamtwin.extras import check
from pamtwin.outputs import FileLock, check_output, write_text
from pamtwin.progress import Progress


#: The lock file a running sweep holds in its output folder (its pid; see :class:`pamtwin.outputs.FileLock`).
LOCK = ".pamtwin-sweep.lock"


@dataclasses.dataclass
class SweepOutcome:
    outdir: pathlib.Path
    table: pathlib.Path
    planned: int                  # sweep points
    unique_runs: int              # distinct run ids
    skipped: int                  # run ids already in the table
    executed: int                 # runs done by this call
    counts: dict                  # status -> runs done by this call
    remaining: int                # run ids still missing (max_runs, interrupt)
    cluster_start_s: float = 0.0
    run_phase_s: float = 0.0
    total_s: float = 0.0
    workers: int = 0
    plots: list = dataclasses.field(default_factory=list)
    report: pathlib.Path | None = None
    rows: list = dataclasses.field(default_factory=list)


def rows_for(entries: list[PlanEntry], cells: dict, keys: list[str]) -> list[dict]:
    """One table row per point of a run: the run's cells, then each point's own values."""
    out = []
    for e in entries:
        row = dict(cells)
        row.update({"point": e.index, "study": e.study, "controller_type": e.task.controller_type,
                    "scenario": e.task.scenario, "duration_s": e.task.duration_s,
                    "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
        for k in keys:
            row[k] = e.point.get(k)
        out.append(row)
    return out


def local_cluster(n: int):
    """``n`` worker processes of one thread each, on loopback only, without a dashboard.

    The worker processes are started with SIGINT ignored (a disposition a
    child inherits): a terminal's Ctrl-C goes to every process of the
    foreground group, and it is this process that stops the sweep and closes
    the cluster; workers that took the signal too would each print a
    traceback while being shut down.
    """
    from distributed import LocalCluster   # Dask only when there is something to run
    try:
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:   # not the main thread
        old = None
    try:
        return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                            dashboard_address=None, silence_logs=logging.ERROR, memory_limit=0)
    finally:
        if old is not None:
            signal.signal(signal.SIGINT, old)


def quiet_shutdown() -> None:
    """Only errors from Dask's loggers while a cluster is closed early (an interrupt): no worker warnings."""
    for name in ("distributed", "distributed.nanny", "distributed.worker", "distributed.scheduler",
                 "distributed.core", "distributed.comm", "distributed.batched", "distributed.client", "tornado",
                 "tornado.application", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL)


def check_table_owner(spec: SweepSpec, outdir: pathlib.Path, force: bool) -> None:
    """``outdir``'s ``results.csv`` (and ``sweep.json``) must be this sweep's, unless ``force``.

    A table is this sweep's when its header begins with the fixed columns and
    holds a column for every swept key, and the folder's ``sweep.json`` (if
    any) names the same sweep.  With ``force``, another sweep's table is kept
    as ``results.csv.bak`` and a new one begins.
    """
    table, meta = outdir / TABLE, outdir / "sweep.json"
    why = None
    if table.is_file() and table.stat().st_size > 0:
        with open(table, "rb") as fh:
            first = fh.readline().decode("utf-8", "replace").strip()
        header = next(csv.reader([first]), [])
        if header[:len(HEAD_COLUMNS)] != HEAD_COLUMNS:
            why = f"{table} is not a sweep table (its header is not {','.join(HEAD_COLUMNS)},...)"
        else:
            missing = [k for k in spec.swept_keys() if k not in header]
            if missing:
                why = f"{table} is another sweep's table (no column {missing[0]})"
    if why is None and meta.is_file():
        try:
            name = json.loads(meta.read_text()).get("name")
        except (ValueError, UnicodeDecodeError, AttributeError):
            name = None
        if name != spec.name:
            why = f"{meta} is of sweep {name!r}, not {spec.name!r}"
    if why is None:
        return
    if not force:
        raise SweepError(f"-o {outdir}: {why}; choose another folder, or --force to start a new table there "
                         f"(the old one kept as {TABLE}.bak)")
    if table.exists():
        os.replace(table, table.with_name(TABLE + ".bak"))


def run_sweep(spec: SweepSpec | str | pathlib.Path, outdir: str | pathlib.Path, *, scheduler: str | None = None,
              workers: int | None = None, keep_logs: bool = False, progress: bool | None = None,
              max_runs: int | None = None, retry_failed: bool = False, density: int = 1,
              plots: bool = True, client=None, force: bool = False, batch: int | None = None) -> SweepOutcome:
    """Run the missing points of a sweep into ``outdir``; see the module doc.

    ``max_runs`` stops after that many new runs (the rest stays missing for a restart);
    ``client`` reuses a ``distributed.Client``; ``force`` starts a new table in a folder
    that holds another sweep's (:func:`check_table_owner`); ``batch`` runs a worker's points
    ``batch`` at a time as one batch of twins (:func:`pamtwin.campaigns.worker.run_points`).
    """
    t_all = time.perf_counter()
    if client is None:
        check("distributed", "sweep", "sweep")      # before any work: Dask is the 'sweep' extra
    if plots:
        check("matplotlib", "sweep", "sweep")       # and so is the figures' matplotlib
    if not isinstance(spec, SweepSpec):
        spec = load_sweep(spec, density=density)
    if workers is not None:
        check_count("--workers", workers, 1)
    if max_runs is not None:
        check_count("--max-runs", max_runs, 0)
    if batch is not None:
        check_count("--batch", batch, 1)
    outdir = check_output(outdir, inputs=[spec.path], flag="-o", folder=True)
    made = not outdir.exists()
    outdir.mkdir(parents=True, exist_ok=True)
    lock = FileLock(outdir / LOCK, f"-o {outdir}: in use by another sweep; wait for it to end or choose another "
                                   f"folder")
    try:
        lock.acquire()
    except BaseException:
        if made:
            outdir.rmdir()
        raise
    try:
        return _sweep_locked(spec, outdir, keep_logs, force, retry_failed, max_runs, plots, client, scheduler,
                             workers, progress, t_all, batch)
    finally:
        lock.release()
        if made and not any(outdir.iterdir()):   # refused before anything was written: no folder left
            outdir.rmdir()


def _sweep_locked(spec, outdir, keep_logs, force, retry_failed, max_runs, plots, client, scheduler, workers,
                  progress, t_all, batch=None) -> SweepOutcome:
    """:func:`run_sweep` once the folder's lock is held."""
    check_table_owner(spec, outdir, force)
    plan = make_plan(spec, outdir, keep_logs)
    keys = spec.swept_keys()
    write_text(outdir / "sweep.json", json.dumps(
        {"name": spec.name, "base": spec.base, "source": str(spec.path) if spec.path else None, "spec": spec.raw,
         "points": [{"point": e.index, "study": e.study, "run_id": e.run_id, **{"values": e.point}} for e in plan]},
        indent=1, default=str))
    table = ResultsTable(outdir / TABLE, columns_for(spec))
    table.open()
    done_status: dict[str, str] = {}
    for r in table.read():
        done_status[r["run_id"]] = r["status"]
    by_id: dict[str, list[PlanEntry]] = {}
    for e in plan:
        by_id.setdefault(e.run_id, []).append(e)
    # a run id done for another point (same resolved inputs) still gets a row for this point
    have_points = {point_key(r["study"], {k: parse_cell(k, r.get(k, "")) for k in keys if r.get(k, "") != ""})
                   for r in table.read()}
    fill = []
    todo = []
    for rid, entries in by_id.items():
        st = done_status.get(rid)
        if st is None or (st == "failed" and retry_failed):
            todo.append(rid)
        else:
            missing = [e for e in entries if point_key(e.study, e.point) not in have_points]
            if missing:
                src = next(r for r in table.read() if r["run_id"] == rid)
                fill += rows_for(missing, {k: parse_cell(k, v) for k, v in src.items()}, keys)
    if fill:
        table.append(fill)
    skipped = len(by_id) - len(todo)
    if max_runs is not None:
        todo = todo[:max_runs]
    counts = {s: 0 for s in STATUSES}
    out = SweepOutcome(outdir, table.path, len(plan), len(by_id), skipped, 0, counts, len(by_id) - skipped)
    if todo:
        _run(todo, by_id, keys, table, out, spec.name, client, scheduler, workers, progress, batch)
    rows = [r for r in load_results(table.path) if r.get("run_id") in by_id]
    out.rows = rows
    if plots and rows:
        out.plots = summary_plots(rows, spec, outdir, robot_metric_columns(spec.robot) if spec.robot else None)
    if spec.report and rows:
        out.report = write_report(spec, rows, outdir)
    out.total_s = time.perf_counter() - t_all
    return out


def _run(todo: list[str], by_id: dict[str, list[PlanEntry]], keys: list[str], table: ResultsTable,
         out: SweepOutcome, name: str, client, scheduler: str | None, workers: int | None, progress,
         batch: int | None = None) -> None:
    """Submit ``todo`` to Dask and append each result as it arrives; closes what it started.

    With ``batch`` > 1 a task is ``batch`` points run as one batch of twins (on one thread: the
    workers already take the cores), the points ordered by their parameter overrides first so that
    points of one model structure (a tube or none) tend to share a batch.  A robot base's points
    (the Delta's, a joint-space robot's) run one by one: the batch twin is the testbed's.
    """
    chunks = [[rid] for rid in todo]
    if batch and batch > 1 and all(by_id[r][0].task.robot is None for r in todo):
        order = sorted(todo, key=lambda r: json.dumps(by_id[r][0].task.raw.get("params") or {}, sort_keys=True,
                                                      default=str))
        chunks = [order[i:i + batch] for i in range(0, len(order), batch)]
    from distributed import Client, as_completed   # Dask only when there is something to run
    cluster = own_client = None
    finished = False
    try:
        t0 = time.perf_counter()
        if client is None:
            if scheduler:
                try:
                    own_client = Client(scheduler, timeout="20s")
                except Exception as exc:  # noqa: BLE001
                    raise SweepError(f"--scheduler {scheduler}: cannot connect ({type(exc).__name__}: {exc})") from None
            else:
                n = min(workers or os.cpu_count() or 1, len(chunks))
                cluster = local_cluster(n)
                own_client = Client(cluster)
            client = own_client
        if any(by_id[r][0].task.kind == "closed-loop" for r in todo):
            client.run(warm)
        info = client.scheduler_info(n_workers=-1) if _has_n_workers(client) else client.scheduler_info()
        out.workers = len(info["workers"])
        out.cluster_start_s = time.perf_counter() - t0
        t1 = time.perf_counter()
        futs = {}
        for chunk in chunks:
            if len(chunk) == 1:
                f = client.submit(run_point, by_id[chunk[0]][0].task, key=f"pamtwin-sweep-{chunk[0]}", pure=False)
            else:
                f = client.submit(run_points, [by_id[rid][0].task for rid in chunk],
                                  key=f"pamtwin-sweep-batch-{chunk[0]}-{len(chunk)}", pure=False)
            futs[f] = chunk
        failed = 0
        with Progress(len(todo), f"sweep {name}", enabled=progress) as bar:
            bar.update(0, f"done 0 failed 0 remaining {len(todo)}")
            for fut in as_completed(list(futs)):
                chunk = futs[fut]
                try:
                    got = fut.result()
                    results = got if isinstance(got, list) else [got]
                except Exception as exc:  # noqa: BLE001 - a lost worker, a task killed: recorded
                    results = [PointResult(rid, "failed", f"{type(exc).__name__}: {exc}".splitlines()[0])
                               for rid in chunk]
                fut.release()
                for rid, res in zip(chunk, results):
                    table.append(rows_for(by_id[rid], res.cells(), keys))
                    out.counts[res.status] += 1
                    failed += res.status != "complete"
                    out.executed += 1
                    out.remaining -= 1
                bar.update(out.executed, f"done {out.executed} failed {failed} remaining {len(todo) - out.executed}")
            finished = True
        out.run_phase_s = time.perf_counter() - t1
    finally:
        if not finished:
            quiet_shutdown()   # stopped early: the workers' shutdown warnings are not the user's news
        if own_client is not None:
            own_client.close()
        if cluster is not None:
            cluster.close()


def _has_n_workers(client) -> bool:
    """Newer ``distributed`` lists only 5 workers unless asked for all (``n_workers=-1``)."""
    try:
        return "n_workers" in inspect.signature(client.scheduler_info).parameters
    except (TypeError, ValueError):
        return False
