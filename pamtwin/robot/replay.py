"""Replay a robot's log (the Delta's, a joint-space robot's) on that robot's twin: the recorded inputs, the twin's
response, written as a robot log.

A log whose metadata names a robot other than the testbed (``robot`` in the ``pamtwin`` record: ``pamtwin run
delta-pick-place -o d.mcap``) is replayed here; :func:`pamtwin.analysis.replay.replay` sends it.

Modes (:data:`ROBOT_MODES`)
    ``open``: the twin starts from the recording's first sample (every joint's ``q`` and ``qd``, every
    muscle's pressure ``p``, the payload) and every muscle's valve is driven by its recorded ``u`` (held over
    each sample period, as the contract says for valve voltages).  ``pressure``: the valves are bypassed; the
    muscles follow their recorded pressures (linearly interpolated).  Both apply the payload as recorded
    (a carried part picked and placed) and a recorded external torque on the first joint.  ``closed`` (the
    recording's controller) is the testbed's only: a robot's controller needs its scenario's task.
Time base
    The twin steps at its own control period from the recording's first time to its last; the output holds
    one sample per control period from 0 (a twin's log samples once per period: its own times).
Parameters
    ``params`` (a robot's parameter file; the command line's ``--profile`` is the robot's), else the file the
    recorded scenario names, else the robot's profile whose parameters, with the recorded scenario's overrides,
    are those the log records (the run's ``--profile``); then the recorded scenario's overrides, then
    ``overrides`` (``--set``).
Output
    A robot log: ``/pam/sample`` (the first joint as "the arm"), the per-joint and per-muscle topics, ``/tf``
    and ``/scene``, and metadata naming the robot, so ``pamtwin compare LOG OUT`` compares every joint and
    muscle.
"""
from __future__ import annotations

import json
import math
import pathlib
from typing import Any, Mapping

import numpy as np

from pamtwin.config import load_yaml
from pamtwin.errors import ParameterError, ReplayError
from pamtwin.log.robot import read_robot
from pamtwin.outputs import check_log_output
from pamtwin.params import is_robot_file
from pamtwin.robot import load_robot
from pamtwin.robot.driver import own_stage
from pamtwin.robot.setup import load_setup
from pamtwin.run.drivers import Command, RecordedInputs
from pamtwin.robot.run import robot_log_sinks
from pamtwin.run.loop import ArrayCollector, timed_run

__all__ = ["ROBOT_MODES", "aligned", "is_robot_log", "log_robot", "replay_robot", "replay_setup", "robot_setup"]

#: the replay modes of a robot's log
ROBOT_MODES = ("open", "pressure")
#: the robot of the testbed's logs (replayed by :mod:`pamtwin.analysis.replay`)
TESTBED = "testbed"
#: the ``/pam/sample`` fields of the first joint and the first two muscles, returned to the caller
ALIAS_FIELDS = ("angle_rad", "velocity_rad_s", "p1_pa", "p2_pa", "u1_v", "u2_v", "f1_n", "f2_n", "payload_kg")


def log_robot(log) -> str | None:
    """The name of the robot a log's metadata names (``testbed`` for the testbed's runs), or None."""
    meta = log.json_meta("robot") if hasattr(log, "json_meta") else None
    name = meta.get("name") if isinstance(meta, dict) else None
    return name if isinstance(name, str) else None


def is_robot_log(log) -> bool:
    """Whether ``log`` is a robot's log (its metadata names a robot other than the testbed)."""
    name = log_robot(log)
    return name is not None and name != TESTBED


def log_name(log) -> str:
    return pathlib.Path(log.path).name if getattr(log, "path", None) else "recording"


def robot_setup(spec, path=None, overrides: Mapping[str, Any] | None = None):
    """A robot's parameters from its parameter file ``path`` (default its default profile): its code's own
    ``load_setup`` (the Delta's) or :func:`pamtwin.robot.setup.load_setup`."""
    own = own_stage(spec, "load_setup")
    return own(path, overrides) if own is not None else load_setup(spec, path, overrides)


def _same_physics(setup, recorded) -> bool:
    """Whether ``setup``'s twin parameters are those a log records (its ``params`` metadata, as JSON)."""
    mine = json.loads(json.dumps(setup.params.to_dict(), sort_keys=True))
    return {k: recorded.get(k) for k in mine} == mine


def _base_file(log, spec, scenario: Mapping, recorded_overrides: Mapping) -> pathlib.Path:
    name = log_name(log)
    recorded = scenario.get("params_file")
    if recorded:
        p = pathlib.Path(str(recorded))
        for c in ([p] if p.is_absolute() else [spec.folder / "scenarios" / p, spec.folder / p]):
            if c.is_file():
                return c
        raise ReplayError(f"{name}: its scenario ran with params_file = {recorded!r}, not found here; give that "
                          f"file with --params FILE")
    params = log.json_meta("params") if hasattr(log, "json_meta") else None
    profiles = [spec.default_profile] + [p for p in spec.profiles if p != spec.default_profile]
    if not isinstance(params, dict):
        return spec.profile_path(profiles[0])
    for prof in profiles:
        path = spec.profile_path(prof)
        if _same_physics(robot_setup(spec, path, recorded_overrides), params):
            return path
    raise ReplayError(f"{name}: the parameters it records are none of robot {spec.name}'s profiles "
                      f"({', '.join(profiles)}) with its scenario's overrides: give the file it ran with, "
                      f"--params FILE, or replay it on a profile, --profile NAME")


def replay_setup(log, spec, params=None, overrides: Mapping[str, Any] | None = None):
    """The robot's parameters of a replay of ``log``: the file (``params``, else the recorded one, else the
    robot's profile the log's parameters are), the recorded scenario's overrides, then ``overrides``.

    Returns ``(setup, file, overrides applied)``."""
    sc = log.json_meta("scenario") if hasattr(log, "json_meta") else None
    sc = sc if isinstance(sc, dict) else {}
    rec = sc.get("params") if isinstance(sc.get("params"), dict) else {}
    if params is not None:
        path = pathlib.Path(params)
        if path.is_file() and not is_robot_file(load_yaml(path, ParameterError)):
            raise ReplayError(f"--params {path}: not a robot's parameter file (no physics_file); a log of robot "
                              f"{spec.name} is replayed on {spec.name}'s parameters ({spec.folder.name}/params/*.yaml, "
                              f"--profile {'|'.join(spec.profiles)})")
    else:
        path = _base_file(log, spec, sc, rec)
    ov = {**rec, **(overrides or {})}
    return robot_setup(spec, path, ov), path, ov


class RecordedRobotInputs:
    """A robot's recorded inputs, one row per control period: valve voltages or pressures (in the twin's muscle
    order), the payload (changed where the recording's changes: a part picked or placed) and the external
    torque on the first joint."""

    def __init__(self, u_v=None, p_pa=None, payload_kg=None, tau_ext_nm=None):
        self.inputs = RecordedInputs(u_v=u_v, p_pa=p_pa)
        self.payload = None if payload_kg is None else np.asarray(payload_kg, float).tolist()
        self.tau = None if tau_ext_nm is None else np.asarray(tau_ext_nm, float).tolist()
        self.k = 0

    def reset(self, twin) -> None:
        self.inputs.reset(twin)
        self.k = 0

    def __call__(self, t: float, twin) -> Command:
        k = self.k
        self.k += 1
        if self.payload is not None and self.payload[k] != twin.payload_kg:
            twin.set_payload(self.payload[k])
        cmd = self.inputs(t, twin)
        return cmd if self.tau is None else cmd._replace(tau_ext_nm=self.tau[k])


def _first(x: np.ndarray) -> float | None:
    ok = np.isfinite(x)
    return float(x[ok][0]) if ok.any() else None


def aligned(rl):
    """The joints' and muscles' topics (a :class:`pamtwin.log.robot.RobotLog`, or None) at the times every one
    of them has a sample at: all of them in a finalized log; a recovered log (cut in the middle of a burst)
    may hold more samples of some topics than of others."""
    if rl is None:
        return None
    topics = [*rl.joints.values(), *rl.muscles.values()]
    t = topics[0]["t_s"] if topics else np.zeros(0)
    for a in topics:
        t = np.intersect1d(t, a["t_s"])
    for group in (rl.joints, rl.muscles):
        for n, a in group.items():
            if not np.array_equal(a["t_s"], t):
                group[n] = {k: v[np.isin(a["t_s"], t)] for k, v in a.items()}
    return rl


def robot_inputs(log, spec, mode: str, dt: float, muscle_order) -> dict:
    """The recording's inputs on the twin's grid of period ``dt``: the initial state, the driver's rows.

    ``muscle_order``: the twin's muscles (its actuators' names) in the order its ``step`` takes them."""
    name = log_name(log)
    names = list(spec.joints)
    rl = aligned(read_robot(log))
    joints = rl.joints if rl is not None else {}
    muscles = rl.muscles if rl is not None else {}
    lacks = [j for j in names if j not in joints] + [m for m in spec.muscles if m not in muscles]
    if lacks:
        raise ReplayError(f"{name}: a log of robot {spec.name} needs the topics of every joint and muscle "
                          f"(/pam/joint/<name>, /pam/muscle/<name>); it lacks {', '.join(lacks)}")
    t = joints[names[0]]["t_s"]
    if len(t) < 2:
        raise ReplayError(f"{name}: needs at least 2 samples to replay")
    if not np.isfinite(t).all() or np.any(np.diff(t) <= 0):
        raise ReplayError(f"{name}: t_s must be finite and increase strictly")
    tr = t - t[0]
    n = int(math.floor(tr[-1] / dt + 1e-9)) + 1
    grid = np.arange(n) * dt
    hold = np.clip(np.searchsorted(tr, grid + 1e-9 * dt, side="right") - 1, 0, len(tr) - 1)
    theta, qd = [], []
    for j in names:
        q0 = _first(joints[j]["q_rad"])
        if q0 is None:
            raise ReplayError(f"{name}: joint {j}: q_rad has no finite sample (the initial state needs it)")
        theta.append(q0)
        qd.append(_first(joints[j]["qd_rad_s"]) or 0.0)
    for j in names[1:]:
        if np.isfinite(joints[j]["tau_ext_nm"]).any():
            raise ReplayError(f"{name}: joint {j} records an external torque; a replay applies the first "
                              f"joint's only (the contract's one-joint alias)")
    u = p = None
    if mode == "open":
        cols = []
        for m in muscle_order:
            x = muscles[m]["u_v"]
            if not np.isfinite(x).all():
                k = int(np.argmin(np.isfinite(x)))
                raise ReplayError(f"{name}: --mode open needs every muscle's valve command u_v in every sample; "
                                  f"muscle {m} lacks it at sample {k} (t = {t[k]:.6g} s): --mode pressure "
                                  f"replays the recorded pressures")
            cols.append(x[hold])
        u = np.column_stack(cols)
    else:
        cols = []
        for m in muscle_order:
            x = muscles[m]["p_pa"]
            ok = np.isfinite(x)
            if not ok.any():
                raise ReplayError(f"{name}: --mode pressure needs every muscle's pressure p_pa; muscle {m} "
                                  f"has no finite sample")
            if np.any(x[ok] <= 0):
                raise ReplayError(f"{name}: muscle {m}: recorded pressures must be absolute (> 0 Pa); min "
                                  f"{x[ok].min():.4g} Pa")
            cols.append(np.interp(grid, tr[ok], x[ok]))
        p = np.column_stack(cols)
    pres0 = [_first(muscles[m]["p_pa"]) for m in muscle_order]
    sig = log.signals if hasattr(log, "signals") else {}
    pay = None
    if "payload_kg" in sig and "t_s" in sig:     # /pam/sample's payload at the joints' times
        ts, pk = np.asarray(sig["t_s"], float), np.asarray(sig["payload_kg"], float)
        at = np.searchsorted(ts, t)
        if len(ts) and np.all(at < len(ts)) and np.array_equal(ts[np.minimum(at, len(ts) - 1)], t):
            pay = pk[at]
    payload = None
    if pay is not None and np.isfinite(pay).all():
        payload = pay[hold]
    te = joints[names[0]]["tau_ext_nm"]
    tau = None
    if np.isfinite(te).any():
        ok = np.isfinite(te)
        tau = np.interp(grid, tr[ok], te[ok])
    return {"n": n, "theta": theta, "qd": qd, "pressures": pres0, "payload": payload, "u": u, "p": p, "tau": tau}


def _muscle_order(twin) -> list[str]:
    import mujoco
    return [mujoco.mj_id2name(twin.model, mujoco.mjtObj.mjOBJ_ACTUATOR, int(i)) for i in twin.physics.ids]


def replay_robot(log, mode: str, out=None, params=None, overrides: Mapping[str, Any] | None = None,
                 progress: bool | None = None) -> dict:
    """Replay a robot's ``log`` (read by :func:`pamtwin.log.read_log`) on its robot's twin in ``mode``; writes a
    robot log to ``out`` (if given).

    Returns ``{"signals": the first joint's and muscles' /pam/sample fields on the twin's grid, "joints":
    every joint's ``q_rad`` and "muscles": every muscle's ``p_pa`` on that grid (by name), "wall_s", "samples",
    "mode", "simulated_s", "robot"}``.
    """
    from pamtwin.run.session import robot_session
    name = log_name(log)
    robot = log_robot(log)
    if mode not in ROBOT_MODES:
        raise ReplayError(f"{name}: --mode {mode}: a log of robot {robot} is replayed in the modes "
                          f"{', '.join(ROBOT_MODES)} (--mode closed is the testbed's only)")
    try:
        spec = load_robot(robot)
    except Exception as exc:  # noqa: BLE001 - any failure to find the robot is said in one line
        raise ReplayError(f"{name}: its metadata names robot {robot!r}, which this package does not have "
                          f"({exc})") from None
    if out is not None:
        check_log_output(out, inputs=[getattr(log, "path", None)], flag="-o")
    setup, path, ov = replay_setup(log, spec, params, overrides)

    def prepare(twin):
        inp = robot_inputs(log, spec, mode, twin.control_dt_s, _muscle_order(twin))
        payload0 = float(inp["payload"][0]) if inp["payload"] is not None else setup.params.arm.payload_kg
        twin.reset(theta=inp["theta"], pressures_pa=inp["pressures"] if None not in inp["pressures"] else None,
                   payload_kg=payload0)
        if any(inp["qd"]):
            twin.data.qvel[twin.dadr] = inp["qd"]
        return RecordedRobotInputs(inp["u"], inp["p"], inp["payload"], inp["tau"]), inp["n"]

    sc = {"name": f"replay:{name}", "kind": "replay", "mode": mode, "recording": str(getattr(log, "path", "")),
          "recording_source": getattr(log, "source", ""), "robot": spec.name, "params_file": str(path),
          "params": dict(ov)}
    with robot_session(setup, prepare) as s:
        twin, p = s.twin, s.params
        rows = ArrayCollector(ALIAS_FIELDS)
        each = JointsAndMuscles(twin, spec)
        sinks: list = [rows, each]
        if out is not None:
            sinks = [*robot_log_sinks(out, sc, setup, twin, _no_references), rows, each]
        timing = timed_run(twin, s.driver, s.n_steps, sinks, f"replay {mode}", progress)
    sig = rows.arrays()
    sig["t_s"] = np.arange(len(rows.rows)) * p.sim.control_dt_s
    joints, muscles = each.arrays()
    return {"signals": sig, "joints": joints, "muscles": muscles, "wall_s": timing["wall_s"],
            "samples": s.n_steps, "mode": mode, "simulated_s": timing["duration_s"], "robot": spec.name}


class JointsAndMuscles:
    """A sink: every joint's angle and every muscle's pressure of each sample, by the robot's names."""

    def __init__(self, twin, spec):
        m = twin.model
        ix = spec.indices(m)
        self.twin, self.spec = twin, spec
        self._qadr = [int(a) for a in ix.qpos_adr]
        order = _muscle_order(twin)
        self._pkeys = [f"p{order.index(n) + 1}_pa" for n in spec.muscles]
        self.q: list[list[float]] = []
        self.p: list[list[float]] = []

    def write(self, smp: dict) -> None:
        qpos = self.twin.data.qpos.tolist()
        self.q.append([qpos[a] for a in self._qadr])
        self.p.append([smp[k] for k in self._pkeys])

    def close(self, status: str, reason: str, t_end_s: float) -> None:
        pass

    def arrays(self) -> tuple[dict, dict]:
        q = np.array(self.q, float).reshape(len(self.q), len(self._qadr))
        p = np.array(self.p, float).reshape(len(self.p), len(self._pkeys))
        return ({j: {"q_rad": q[:, i].copy()} for i, j in enumerate(self.spec.joints)},
                {n: {"p_pa": p[:, i].copy()} for i, n in enumerate(self.spec.muscles)})


def _no_references(smp):
    """A replay has no joint references: the contract's fill rule (the measured values)."""
    return None, None
