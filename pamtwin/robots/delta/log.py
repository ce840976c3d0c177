"""The run-log contract's extension for many axes (version 1): one ``/pam/axis/<name>`` topic per axis and ``/pam/plate``.

``/pam/sample`` stays what it is (docs/log-format.md): a Delta run writes
it too, through the one loop, with axis 1 as "the arm" (``angle_rad`` is
``axis_1``'s angle) and the six muscles as ``p1..p6``, ``u1..u6``,
``f1..f6``, ``s1..s6`` (muscles in model order ``axis_1_a, axis_1_b,
axis_2_a, ...``); a 1-DOF reader reads it unchanged.  The extension adds,
once per control period and at the same ``log_time``:

* ``/pam/axis/axis_1`` .. ``axis_3`` (schema ``pamtwin.DeltaAxis.v1``):
  :data:`AXIS_FIELDS`, the axis's joint and its two muscles ``a`` (shortens
  as the angle grows) and ``b``;
* ``/pam/plate`` (schema ``pamtwin.DeltaPlate.v1``): :data:`PLATE_FIELDS`,
  the plate in the base frame, its reference, tilt and the chains' closure.

Fill rule as on ``/pam/sample``: a reference a source lacks equals the
measured value.  The version is in the schema names; a reader that does not
know a version leaves its topics in ``RunLog.extra``.
"""
from __future__ import annotations

import dataclasses
import math
import numpy as np
import orjson

from pamtwin.robots.delta.params import AXES
from pamtwin.log.contract import object_schema
from pamtwin.log.reader import RunLog

CONTRACT_VERSION = 1
AXIS_TOPIC = "/pam/axis/{}"
PLATE_TOPIC = "/pam/plate"
AXIS_SCHEMA_NAME = f"pamtwin.DeltaAxis.v{CONTRACT_VERSION}"
PLATE_SCHEMA_NAME = f"pamtwin.DeltaPlate.v{CONTRACT_VERSION}"

AXIS_FIELDS: dict[str, tuple[str, str]] = {
    "t_s": ("s", "time since the start of the run"),
    "angle_rad": ("rad", "joint angle, the upper arm below the horizontal"),
    "velocity_rad_s": ("rad/s", "joint angular velocity"),
    "angle_ref_rad": ("rad", "joint reference (equals angle_rad where there is none)"),
    "pa_pa": ("Pa", "absolute pressure of muscle a (shortens as the angle grows)"),
    "pb_pa": ("Pa", "absolute pressure of muscle b"),
    "pa_ref_pa": ("Pa", "pressure reference of muscle a (equals pa_pa where there is none)"),
    "pb_ref_pa": ("Pa", "pressure reference of muscle b (equals pb_pa where there is none)"),
    "ua_v": ("V", "valve a command, 0-10 V, 5 V closed"),
    "ub_v": ("V", "valve b command"),
    "fa_n": ("N", "tension of muscle a"),
    "fb_n": ("N", "tension of muscle b"),
    "tau_ref_nm": ("N m", "torque reference of the axis (null where there is none)"),
}
PLATE_FIELDS: dict[str, tuple[str, str]] = {
    "t_s": ("s", "time since the start of the run"),
    "x_m": ("m", "plate centre, base frame"), "y_m": ("m", ""), "z_m": ("m", ""),
    "x_ref_m": ("m", "plate reference (equals x_m where there is none)"), "y_ref_m": ("m", ""), "z_ref_m": ("m", ""),
    "tilt_rad": ("rad", "angle between the plate's normal and the base's"),
    "closure_m": ("m", "largest distance of a forearm rod's end from its anchor on the plate"),
    "payload_kg": ("kg", "payload at the plate"),
}


_schema = object_schema


AXIS_SCHEMA = _schema(AXIS_SCHEMA_NAME, AXIS_FIELDS)
PLATE_SCHEMA = _schema(PLATE_SCHEMA_NAME, PLATE_FIELDS)


class DeltaTopics:
    """A sink of the one loop that writes the extension's topics of each sample through the run log's writer.

    It reads the Delta twin at the sample's time (the loop hands the sample to the sinks before it steps)
    and the references of the driver's last command (``driver.last``: a :class:`References` or None).
    """

    def __init__(self, writer, twin, driver):
        self.writer, self.twin, self.driver = writer, twin, driver
        self._channels = []
        for k, ax in enumerate(AXES):
            self._channels.append(writer.stream.channel(AXIS_TOPIC.format(ax), AXIS_SCHEMA_NAME, AXIS_SCHEMA))
        self._plate = writer.stream.channel(PLATE_TOPIC, PLATE_SCHEMA_NAME, PLATE_SCHEMA)

    def write(self, smp: dict) -> None:
        t = smp["t_s"]
        ns = int(round(t * 1e9))
        tw = self.twin
        ref = getattr(self.driver, "last", None)
        th, w = tw.angles_rad(), tw.velocities_rad_s()
        for k, log in enumerate(self._channels):
            a, b = 2 * k + 1, 2 * k + 2
            msg = {"t_s": t, "angle_rad": float(th[k]), "velocity_rad_s": float(w[k]),
                   "angle_ref_rad": float(th[k]) if ref is None else float(ref.theta_rad[k]),
                   "pa_pa": smp[f"p{a}_pa"], "pb_pa": smp[f"p{b}_pa"],
                   "pa_ref_pa": smp[f"p{a}_ref_pa"], "pb_ref_pa": smp[f"p{b}_ref_pa"],
                   "ua_v": _num(smp[f"u{a}_v"]), "ub_v": _num(smp[f"u{b}_v"]),
                   "fa_n": smp[f"f{a}_n"], "fb_n": smp[f"f{b}_n"],
                   "tau_ref_nm": None if ref is None or ref.tau_nm is None else float(ref.tau_nm[k])}
            log(orjson.dumps(msg), ns)
        x = tw.plate_m()
        xr = x if ref is None else ref.plate_m
        self._plate(orjson.dumps({"t_s": t, "x_m": float(x[0]), "y_m": float(x[1]), "z_m": float(x[2]),
                                  "x_ref_m": float(xr[0]), "y_ref_m": float(xr[1]), "z_ref_m": float(xr[2]),
                                  "tilt_rad": tw.plate_tilt_rad(), "closure_m": tw.constraint_violation_m(),
                                  "payload_kg": tw.payload_kg}), ns)

    def close(self, status: str, reason: str, t_end_s: float) -> None:
        pass


def _num(x):
    return None if x != x else x


@dataclasses.dataclass(frozen=True)
class References:
    """What a Delta driver aimed at over one control period (for the log)."""
    theta_rad: tuple
    plate_m: tuple
    tau_nm: tuple | None = None


@dataclasses.dataclass
class DeltaLog:
    """The extension's topics of a run log as arrays: ``axes[name][field]``, ``plate[field]``."""
    axes: dict[str, dict[str, np.ndarray]]
    plate: dict[str, np.ndarray]


def read_delta(log: RunLog) -> DeltaLog | None:
    """The Delta topics of a log read by :func:`pamtwin.log.reader.read_log`, or None where it has none."""
    if PLATE_TOPIC not in log.extra:
        return None

    def arrays(rows, fields):
        return {f: np.array([math.nan if r.get(f) is None else r[f] for r in rows], dtype=float) for f in fields}
    plate = arrays(log.extra[PLATE_TOPIC], PLATE_FIELDS)
    order = np.argsort(plate["t_s"], kind="stable")
    plate = {k: v[order] for k, v in plate.items()}
    axes = {}
    for ax in AXES:
        rows = log.extra.get(AXIS_TOPIC.format(ax), [])
        a = arrays(rows, AXIS_FIELDS)
        o = np.argsort(a["t_s"], kind="stable")
        axes[ax] = {k: v[o] for k, v in a.items()}
    return DeltaLog(axes, plate)
