"""What a Delta user reads of a run: cycle time, the plate's path error, placement and settling at each
pick and place, peak pressures, valve saturation, and the closed chains' closure and the plate's tilt.

The same function, :func:`delta_metrics`, judges a run in memory (the
:class:`DeltaRecorder` sink of the one loop) and a run log
(:func:`delta_log_metrics`, the ``pamtwin metrics`` of a Delta log).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Mapping

import numpy as np

from pamtwin.robots.delta.params import AXES, muscle_names
from pamtwin.robots.delta.trajectory import PlatePath

#: the band within which a place counts as settled, m
SETTLE_BAND_M = 1e-3
KEYS = ("t_s", "plate_m", "ref_m", "theta_rad", "theta_ref_rad", "p_pa", "u_v", "closure_m", "tilt_rad")


class DeltaRecorder:
    """A sink of the one loop keeping, per control period, the plate, its reference, the joints, pressures,
    valve commands, the chains' closure and the plate's tilt (read from the Delta twin at the sample's time)."""

    def __init__(self, twin, driver):
        self.twin, self.driver = twin, driver
        self.rows: dict[str, list] = {k: [] for k in KEYS}

    def write(self, smp: dict) -> None:
        tw, r = self.twin, self.rows
        ref, plate = getattr(self.driver, "last", None), getattr(self.driver, "last_plate", None)
        x = tw.plate_m().copy()
        th = tw.angles_rad()
        r["t_s"].append(smp["t_s"])
        r["plate_m"].append(x)
        r["ref_m"].append(x if plate is None else plate)
        r["theta_rad"].append(th)
        r["theta_ref_rad"].append(th if ref is None else ref[0])
        r["p_pa"].append([smp[f"p{i}_pa"] for i in range(1, 7)])
        r["u_v"].append([smp[f"u{i}_v"] for i in range(1, 7)])
        r["closure_m"].append(tw.constraint_violation_m())
        r["tilt_rad"].append(tw.plate_tilt_rad())

    def close(self, status: str, reason: str, t_end_s: float) -> None:
        pass

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v, dtype=float) for k, v in self.rows.items()}


@dataclasses.dataclass(frozen=True)
class DeltaMetrics:
    cycle_time_s: float
    path_error_rms_mm: float
    path_error_max_mm: float
    placement_error_mm: tuple[float, ...]       # at each release (the end of the dwell after a pick or place)
    arrival_error_mm: tuple[float, ...]         # when the reference arrives
    settling_s: tuple[float, ...]               # from arrival until within SETTLE_BAND_M for good (NaN: never)
    peak_pressure_bar_gauge: tuple[float, ...]  # per muscle
    valve_saturation: tuple[float, ...]         # share of samples at 0 or 10 V, per valve
    joint_error_max_deg: float
    closure_max_mm: float
    tilt_max_deg: float

    @property
    def placement_error_max_mm(self) -> float:
        return max(self.placement_error_mm) if self.placement_error_mm else math.nan

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["placement_error_max_mm"] = self.placement_error_max_mm
        d["settling_max_s"] = max(self.settling_s) if self.settling_s else math.nan
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


def metric_keys() -> tuple[str, ...]:
    """The keys of :meth:`DeltaMetrics.as_dict`, in its order (a sweep's table has a column for each)."""
    return (*(f.name for f in dataclasses.fields(DeltaMetrics)), "placement_error_max_mm", "settling_max_s")


def delta_metrics(a: Mapping[str, np.ndarray], path: PlatePath, atmospheric_pa: float,
                  dwell_s: float | None = None) -> DeltaMetrics:
    """Metrics of the arrays of a run (:data:`KEYS`) on its path (its moves: where the plate must stop)."""
    t = a["t_s"]
    err = np.linalg.norm(a["plate_m"] - a["ref_m"], axis=1)
    stops = [m for m in path.moves if m.kind in ("place", "pick")]
    starts = sorted(m.t_start_s for m in path.moves)
    place, arrive, settle = [], [], []
    for m in stops:
        nxt = [s for s in starts if s > m.t_end_s + 1e-9]
        release = min(nxt) if nxt else t[-1]
        i_arr = int(np.searchsorted(t, m.t_end_s - 1e-9))
        i_rel = min(int(np.searchsorted(t, release - 1e-9)), len(t) - 1)
        if i_arr >= len(t) or m.t_end_s < t[0] - 1e-9:     # past the run's end, or before its window
            continue
        target = np.asarray(m.target_m)
        e = np.linalg.norm(a["plate_m"][i_arr:i_rel + 1] - target, axis=1)
        arrive.append(1e3 * e[0])
        place.append(1e3 * e[-1])
        outside = np.nonzero(e > SETTLE_BAND_M)[0]
        if len(outside) == 0:
            settle.append(0.0)
        elif outside[-1] == len(e) - 1:
            settle.append(math.nan)
        else:
            settle.append(float(t[i_arr + outside[-1] + 1] - t[i_arr]))
    u = a["u_v"]
    sat = np.mean((u <= 1e-9) | (u >= 10.0 - 1e-9), axis=0) if len(u) else np.zeros(6)
    jerr = np.abs(a["theta_rad"] - a["theta_ref_rad"])
    return DeltaMetrics(
        cycle_time_s=float(path.cycle_time_s),
        path_error_rms_mm=float(1e3 * np.sqrt(np.mean(err ** 2))), path_error_max_mm=float(1e3 * err.max()),
        placement_error_mm=tuple(float(x) for x in place), arrival_error_mm=tuple(float(x) for x in arrive),
        settling_s=tuple(settle),
        peak_pressure_bar_gauge=tuple(float(x) for x in (a["p_pa"].max(0) - atmospheric_pa) / 1e5),
        valve_saturation=tuple(float(x) for x in sat),
        joint_error_max_deg=float(np.degrees(jerr.max())),
        closure_max_mm=float(1e3 * a["closure_m"].max()), tilt_max_deg=float(np.degrees(a["tilt_rad"].max())))


def delta_log_metrics(log, t_start_s: float = 0.0) -> DeltaMetrics:
    """The metrics of a Delta run log (its scenario, from the log's metadata, gives the moves) from
    ``t_start_s`` on: the stops that end before it are left out."""
    from pamtwin.robots.delta.drivers import plate_path
    from pamtwin.robots.delta.log import read_delta
    from pamtwin.robots.delta.scenario import delta_scenario_from_dict
    from pamtwin.errors import LogError
    d = read_delta(log)
    if d is None:
        raise LogError(f"{log.path}: no /pam/plate topic (not a Delta run log)")
    raw = {k: v for k, v in (log.json_meta("scenario") or {}).items() if v is not None}
    sc = delta_scenario_from_dict(raw)
    params = log.json_meta("params") or {}
    dt = float(params["sim"]["control_dt_s"])
    atm = float(params["gas"]["atmospheric_pa"])
    pl, j, mu = d.plate, d.robot.joints, d.robot.muscles
    arrays = {"t_s": pl["t_s"], "plate_m": np.stack([pl["x_m"], pl["y_m"], pl["z_m"]], 1),
              "ref_m": np.stack([pl["x_ref_m"], pl["y_ref_m"], pl["z_ref_m"]], 1),
              "theta_rad": np.stack([j[a]["q_rad"] for a in AXES], 1),
              "theta_ref_rad": np.stack([j[a]["q_ref_rad"] for a in AXES], 1),
              "p_pa": np.stack([mu[m]["p_pa"] for m in muscle_names()], 1),
              "u_v": np.stack([mu[m]["u_v"] for m in muscle_names()], 1),
              "closure_m": pl["closure_m"], "tilt_rad": pl["tilt_rad"]}
    keep = pl["t_s"] >= t_start_s - 1e-12
    if not keep.any():
        raise LogError(f"--start = {t_start_s:g}: after the log's last sample ({pl['t_s'][-1]:g} s)")
    arrays = {k: v[keep] for k, v in arrays.items()}
    return delta_metrics(arrays, plate_path(sc, dt), atm)


def format_delta_metrics(m: DeltaMetrics) -> str:
    f = lambda xs, p=2: ", ".join(f"{x:.{p}f}" for x in xs)  # noqa: E731
    return "\n".join([
        f"cycle time            {m.cycle_time_s:.3f} s",
        f"path error            rms {m.path_error_rms_mm:.2f} mm, max {m.path_error_max_mm:.2f} mm",
        (f"placement error       {f(m.placement_error_mm)} mm (max {m.placement_error_max_mm:.3f} mm)"
         if m.placement_error_mm else "placement error       none: no placement ends within the run"),
        f"arrival error         {f(m.arrival_error_mm)} mm" if m.arrival_error_mm else
        "arrival error         none: no move arrives within the run",
        f"settling (1 mm)       {f(m.settling_s, 3)} s" if m.settling_s else "settling (1 mm)       none",
        f"peak pressures        {f(m.peak_pressure_bar_gauge)} bar gauge",
        f"valve saturation      {f([100 * x for x in m.valve_saturation], 1)} % of samples",
        f"joint error max       {m.joint_error_max_deg:.3f} deg",
        f"closure max           {m.closure_max_mm:.4f} mm; plate tilt max {m.tilt_max_deg:.4f} deg"])
