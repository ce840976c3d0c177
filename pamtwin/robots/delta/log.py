"""The Delta's topic of the run log: ``/pam/plate`` (beside the log contract's topics of any robot).

A Delta run writes ``/pam/sample`` (axis 1 as "the arm", the six muscles as
``p1..p6``, ``u1..u6``, ... in model order ``axis_1_a, axis_1_b, axis_2_a,
...``), the per-joint and per-muscle topics of version 2
(:mod:`pamtwin.log.robot`) and, once per control period at the same
``log_time``, ``/pam/plate`` (schema ``pamtwin.DeltaPlate.v1``):
:data:`PLATE_FIELDS`, the plate in the base frame, its reference, tilt and
the chains' closure.  Fill rule as on ``/pam/sample``: a reference a source
lacks equals the measured value.

Logs written before version 2 hold the axes as ``/pam/axis/<name>`` (schema
``pamtwin.DeltaAxis.v1``) instead: :func:`read_delta` reads them as the
version-2 joints and muscles.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import orjson

from pamtwin.log.contract import object_schema
from pamtwin.log.reader import RunLog
from pamtwin.log.robot import RobotLog, read_robot

PLATE_TOPIC = "/pam/plate"
PLATE_SCHEMA_NAME = "pamtwin.DeltaPlate.v1"
PLATE_FIELDS: dict[str, tuple[str, str]] = {
    "t_s": ("s", "time since the start of the run"),
    "x_m": ("m", "plate centre, base frame"), "y_m": ("m", ""), "z_m": ("m", ""),
    "x_ref_m": ("m", "plate reference (equals x_m where there is none)"), "y_ref_m": ("m", ""), "z_ref_m": ("m", ""),
    "tilt_rad": ("rad", "angle between the plate's normal and the base's"),
    "closure_m": ("m", "largest distance of a forearm rod's end from its anchor on the plate"),
    "payload_kg": ("kg", "payload at the plate"),
}
PLATE_SCHEMA = object_schema(PLATE_SCHEMA_NAME, PLATE_FIELDS)

#: a log before version 2: ``/pam/axis/<name>`` fields -> the version-2 joint's and its muscles' (side a, b)
V1_AXIS_TOPIC = "/pam/axis/{}"
V1_JOINT = {"q_rad": "angle_rad", "qd_rad_s": "velocity_rad_s", "q_ref_rad": "angle_ref_rad", "tau_ref_nm": "tau_ref_nm"}
V1_MUSCLE = {"p_pa": "p{}_pa", "p_ref_pa": "p{}_ref_pa", "u_v": "u{}_v", "f_n": "f{}_n"}


class DeltaTopics:
    """A sink of the one loop that writes ``/pam/plate`` of each sample through the run log's writer.

    It reads the Delta twin at the sample's time (the loop hands the sample to the sinks before it steps)
    and the plate reference of the driver's period (``driver.last_plate``, None where it has none).
    """

    def __init__(self, writer, twin, driver):
        self.twin, self.driver = twin, driver
        self._plate = writer.stream.channel(PLATE_TOPIC, PLATE_SCHEMA_NAME, PLATE_SCHEMA)

    def write(self, smp: dict) -> None:
        t = smp["t_s"]
        tw = self.twin
        x = tw.plate_m()
        xr = getattr(self.driver, "last_plate", None)
        xr = x if xr is None else xr
        self._plate(orjson.dumps({"t_s": t, "x_m": float(x[0]), "y_m": float(x[1]), "z_m": float(x[2]),
                                  "x_ref_m": float(xr[0]), "y_ref_m": float(xr[1]), "z_ref_m": float(xr[2]),
                                  "tilt_rad": tw.plate_tilt_rad(), "closure_m": tw.constraint_violation_m(),
                                  "payload_kg": tw.payload_kg}), int(round(t * 1e9)))

    def close(self, status: str, reason: str, t_end_s: float) -> None:
        pass


@dataclasses.dataclass
class DeltaLog:
    """A Delta log's topics as arrays: ``plate[field]``, and its joints and muscles (``robot``)."""
    plate: dict[str, np.ndarray]
    robot: RobotLog


def _arrays(rows, fields) -> dict[str, np.ndarray]:
    a = {f: np.array([math.nan if r.get(f) is None else r[f] for r in rows], dtype=float) for f in fields}
    o = np.argsort(a["t_s"], kind="stable")
    return {k: v[o] for k, v in a.items()}


def read_delta(log: RunLog, joints=("axis_1", "axis_2", "axis_3")) -> DeltaLog | None:
    """The Delta topics of a log read by :func:`pamtwin.log.reader.read_log`, or None where it has none."""
    if PLATE_TOPIC not in log.extra:
        return None
    plate = _arrays(log.extra[PLATE_TOPIC], PLATE_FIELDS)
    robot = read_robot(log)
    if robot is None:            # before version 2
        robot = RobotLog({}, {})
        for j in joints:
            a = _arrays(log.extra.get(V1_AXIS_TOPIC.format(j), []), ["t_s", *V1_JOINT.values(),
                                                                     *(f.format(s) for s in "ab" for f in V1_MUSCLE.values())])
            robot.joints[j] = {"t_s": a["t_s"], **{k: a[v] for k, v in V1_JOINT.items()}}
            for s in "ab":
                robot.muscles[f"{j}_{s}"] = {"t_s": a["t_s"], **{k: a[v.format(s)] for k, v in V1_MUSCLE.items()}}
    return DeltaLog(plate, robot)
