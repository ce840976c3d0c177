"""The run-log contract, version 2: a robot's joints and muscles by name, for any robot.

Beside ``/pam/sample`` (version 1, kept: see below), a run writes once per
control period, at the sample's ``log_time``:

* ``/pam/joint/<joint>`` (schema ``pamtwin.Joint.v2``): :data:`JOINT_FIELDS`,
  one topic per joint of the robot's description (``robot.yaml``);
* ``/pam/muscle/<muscle>`` (schema ``pamtwin.Muscle.v2``): :data:`MUSCLE_FIELDS`,
  one topic per muscle, ``p_sensed_pa`` being what its pressure sensor reads
  (lag, offset: what the controller sees), ``p_pa`` the true pressure.

The metadata record ``pamtwin`` gains ``robot`` (the description, as JSON)
and ``robot_hash`` (SHA-256 of that JSON), so a reader knows the names
without the package's files.

Why ``/pam/sample`` stays, for every robot: every reader of the project
(metrics, compare, replay, fit), the hardware imports and users' own tools
speak it, and the recordings of the bench are imported into it; for a
one-joint robot it carries the same values as the v2 topics, so it is the
alias a v1 reader reads unchanged.  Fill rule as in version 1: a reference a
source lacks equals the measured value; a value a source lacks is null.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from typing import Callable, Mapping

import numpy as np
import orjson

from pamtwin.log.contract import object_schema

JOINT_TOPIC = "/pam/joint/{}"
MUSCLE_TOPIC = "/pam/muscle/{}"
JOINT_SCHEMA_NAME = "pamtwin.Joint.v2"
MUSCLE_SCHEMA_NAME = "pamtwin.Muscle.v2"

JOINT_FIELDS: dict[str, tuple[str, str]] = {
    "t_s": ("s", "time since the start of the run"),
    "q_rad": ("rad", "joint angle"),
    "qd_rad_s": ("rad/s", "joint angular velocity"),
    "q_ref_rad": ("rad", "joint reference (equals q_rad where there is none)"),
    "tau_ref_nm": ("N m", "torque reference of the joint's cascade (null where there is none)"),
    "tau_ext_nm": ("N m", "external torque on the joint (null where there is none)"),
}
MUSCLE_FIELDS: dict[str, tuple[str, str]] = {
    "t_s": ("s", "time since the start of the run"),
    "p_pa": ("Pa", "absolute pressure in the muscle"),
    "p_sensed_pa": ("Pa", "what its pressure sensor reads (lag, offset), absolute"),
    "p_ref_pa": ("Pa", "pressure reference (equals p_pa where there is none)"),
    "u_v": ("V", "valve command, 0-10 V, 5 V closed (null with prescribed pressures)"),
    "f_n": ("N", "tension"),
    "s_m": ("m", "length"),
}


_schema = object_schema


JOINT_SCHEMA = _schema(JOINT_SCHEMA_NAME, JOINT_FIELDS)
MUSCLE_SCHEMA = _schema(MUSCLE_SCHEMA_NAME, MUSCLE_FIELDS)


def robot_metadata(spec) -> dict[str, str]:
    """The ``robot`` and ``robot_hash`` entries of the log's metadata for a :class:`~pamtwin.robot.RobotSpec`."""
    from pamtwin.config import to_plain
    plain = {k: v for k, v in to_plain(dataclasses.asdict(spec)).items() if k != "folder"}
    text = json.dumps(plain, sort_keys=True)
    return {"robot": text, "robot_hash": hashlib.sha256(text.encode()).hexdigest()}


#: ``references(sample) -> (q_ref per joint or None, tau_ref per joint or None)``
References = Callable[[Mapping[str, float]], tuple]


def sample_references(smp: Mapping[str, float]) -> tuple:
    """A one-joint robot's references: those of ``/pam/sample``."""
    return (smp["angle_ref_rad"],), (smp.get("tau_ref_nm"),)


class RobotTopics:
    """A sink of the one loop: the v2 topics of each sample, through a run log's stream.

    ``spec`` names the joints and muscles, ``twin`` is read at the sample's time (the loop hands the
    sample to its sinks before it steps), ``references`` gives the joint references of the period.
    Each sample's values are taken as a tuple and encoded when the stream hands its held samples to
    the SDK (:meth:`pamtwin.log.writer.RunStream.add_companion`): in bursts, as ``/pam/sample`` is.
    """

    def __init__(self, stream, spec, twin, references: References = sample_references):
        import mujoco
        m = twin.model
        self.twin, self.references = twin, references
        ix = spec.indices(m)
        self._qadr, self._dadr = [int(a) for a in ix.qpos_adr], [int(a) for a in ix.dof_adr]
        pam = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in twin.physics.ids]
        nums = [pam.index(name) + 1 for name in spec.muscles]     # sample field numbers
        self._keys = [(f"p{n}_pa", f"p{n}_ref_pa", f"u{n}_v", f"f{n}_n", f"s{n}_m", n - 1) for n in nums]
        self._joints = [stream.channel(JOINT_TOPIC.format(j), JOINT_SCHEMA_NAME, JOINT_SCHEMA) for j in spec.joints]
        self._muscle_logs = [stream.channel(MUSCLE_TOPIC.format(n), MUSCLE_SCHEMA_NAME, MUSCLE_SCHEMA)
                             for n in spec.muscles]
        self._sensed = twin.sensor_pressures_pa
        self._rows: list[tuple] = []
        stream.add_companion(self.flush)

    def write(self, smp: dict) -> None:
        d = self.twin.data
        q_ref, tau_ref = self.references(smp)
        qpos, qvel = d.qpos.tolist(), d.qvel.tolist()     # lists, then picked: a fancy index costs a microsecond
        self._rows.append((smp, [qpos[a] for a in self._qadr], [qvel[a] for a in self._dadr], q_ref, tau_ref,
                           self._sensed()))

    def flush(self) -> None:
        rows = self._rows
        if not rows:
            return
        dumps = orjson.dumps
        for smp, q, qd, q_ref, tau_ref, sensed in rows:
            t = smp["t_s"]
            ns = int(round(t * 1e9))
            tau_ext = smp.get("tau_ext_nm")
            for k, log in enumerate(self._joints):
                log(dumps({"t_s": t, "q_rad": q[k], "qd_rad_s": qd[k],
                           "q_ref_rad": q[k] if q_ref is None else q_ref[k],
                           "tau_ref_nm": None if tau_ref is None else tau_ref[k],
                           "tau_ext_nm": tau_ext if k == 0 else None}), ns)
            for (p, pr, u, f, s, i), log in zip(self._keys, self._muscle_logs):
                uv = smp[u]
                log(dumps({"t_s": t, "p_pa": smp[p], "p_sensed_pa": sensed[i], "p_ref_pa": smp[pr],
                           "u_v": None if uv != uv else uv, "f_n": smp[f], "s_m": smp.get(s)}), ns)
        rows.clear()

    def close(self, status: str, reason: str, t_end_s: float) -> None:
        self.flush()


@dataclasses.dataclass
class RobotLog:
    """The v2 topics of a run log as arrays: ``joints[name][field]``, ``muscles[name][field]``."""
    joints: dict[str, dict[str, np.ndarray]]
    muscles: dict[str, dict[str, np.ndarray]]


def read_robot(log) -> RobotLog | None:
    """The v2 topics of a log read by :func:`pamtwin.log.reader.read_log` (sorted by time), or None."""
    joints, muscles = {}, {}
    for topic, rows in log.extra.items():
        for prefix, fields, out in ((JOINT_TOPIC[:-3], JOINT_FIELDS, joints), (MUSCLE_TOPIC[:-3], MUSCLE_FIELDS, muscles)):
            if topic.startswith(prefix + "/"):
                a = {f: np.array([math.nan if r.get(f) is None else r[f] for r in rows], dtype=float) for f in fields}
                o = np.argsort(a["t_s"], kind="stable")
                out[topic[len(prefix) + 1:]] = {k: v[o] for k, v in a.items()}
    if not joints and not muscles:
        return None
    return RobotLog(joints, muscles)


__all__ = ["JOINT_TOPIC", "MUSCLE_TOPIC", "JOINT_FIELDS", "MUSCLE_FIELDS", "RobotTopics", "RobotLog", "read_robot",
           "robot_metadata", "sample_references"]
