"""The run log's Foxglove topics: ``/tf``, ``/scene`` and ``/events`` (see ``docs/log-format.md``).

Foxglove's 3D panel draws messages of its own schemas; these are written as
JSON (``message_encoding = "json"``) with JSON Schemas of the same names
(``foxglove.FrameTransforms``, ``foxglove.SceneUpdate``, ``foxglove.Log``),
holding the subset of each schema's fields that the messages use:

* :class:`TestbedScene` reads the primitives from a compiled MuJoCo model
  (its geoms and tendons), never placed by hand: the geoms of the arm and
  of its payload in frame ``pulley``, the other geoms of the robot in
  ``world``, a ghost of the arm in ``reference``, the muscles as lines along
  their tendon paths, coloured by pressure like the renderer's
  (:mod:`pamtwin.render.view`);
* the transforms ``world -> pulley`` (the arm about its hinge at
  ``angle_rad``) and ``world -> reference`` (at ``angle_ref_rad``);
* :func:`log_message`: a ``foxglove.Log`` event at a simulated time.
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np
import orjson

FRAME_TRANSFORMS_SCHEMA_NAME = "foxglove.FrameTransforms"
SCENE_UPDATE_SCHEMA_NAME = "foxglove.SceneUpdate"
LOG_SCHEMA_NAME = "foxglove.Log"
TF_TOPIC = "/tf"
SCENE_TOPIC = "/scene"
EVENTS_TOPIC = "/events"
#: Rates of ``/tf`` and ``/scene`` (``/pam/sample`` has one message per control period).
TF_RATE_HZ = 100.0
SCENE_RATE_HZ = 10.0
WORLD_FRAME, ARM_FRAME, REFERENCE_FRAME = "world", "pulley", "reference"
#: ``foxglove.Log`` levels.
INFO, WARNING, ERROR = 2, 3, 4

#: Muscle colour by pressure: the renderer's cool-warm map (``pamtwin.render.view``; a test checks they agree).
LOW_RGBA = (0.15, 0.30, 0.95, 1.0)
MID_RGBA = (0.72, 0.40, 0.80, 1.0)
HIGH_RGBA = (0.85, 0.05, 0.10, 1.0)
#: Muscle width relative to the model's tendon width at 0 bar gauge and at the supply pressure (as rendered).
WIDTH_SCALE = (0.7, 1.8)
REF_GHOST_RGBA = (0.15, 0.85, 0.30, 0.35)

# ---- JSON Schemas (the fields of Foxglove's schemas that the messages use) ------------------------
_NUM = {"type": "number"}
_TIME = {"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0},
                                          "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}},
         "required": ["sec", "nsec"]}
_VEC3 = {"type": "object", "properties": {"x": _NUM, "y": _NUM, "z": _NUM}, "required": ["x", "y", "z"]}
_QUAT = {"type": "object", "properties": {"x": _NUM, "y": _NUM, "z": _NUM, "w": _NUM}, "required": ["x", "y", "z", "w"]}
_COLOR = {"type": "object", "properties": {"r": _NUM, "g": _NUM, "b": _NUM, "a": _NUM}, "required": ["r", "g", "b", "a"]}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}, "required": ["position", "orientation"]}
_STR = {"type": "string"}


def _obj(props: dict, title: str | None = None) -> dict:
    out = {"type": "object", "properties": props, "required": list(props)}
    if title:
        out["title"] = title
    return out


def _array(items: dict) -> dict:
    return {"type": "array", "items": items}


_SOLID = _obj({"pose": _POSE, "size": _VEC3, "color": _COLOR})
_CYLINDER = _obj({"pose": _POSE, "size": _VEC3, "bottom_scale": _NUM, "top_scale": _NUM, "color": _COLOR})
_LINE = _obj({"type": {"type": "integer", "enum": [0, 1, 2]}, "pose": _POSE, "thickness": _NUM,
              "scale_invariant": {"type": "boolean"}, "points": _array(_VEC3), "color": _COLOR,
              "colors": _array(_COLOR), "indices": _array({"type": "integer"})})
_ENTITY = _obj({"timestamp": _TIME, "frame_id": _STR, "id": _STR, "lifetime": _TIME, "frame_locked": {"type": "boolean"},
                "metadata": _array(_obj({"key": _STR, "value": _STR})), "arrows": _array({"type": "object"}),
                "cubes": _array(_SOLID), "spheres": _array(_SOLID), "cylinders": _array(_CYLINDER),
                "lines": _array(_LINE), "triangles": _array({"type": "object"}), "texts": _array({"type": "object"}),
                "models": _array({"type": "object"})})


def frame_transforms_schema() -> dict:
    tf = _obj({"timestamp": _TIME, "parent_frame_id": _STR, "child_frame_id": _STR, "translation": _VEC3,
               "rotation": _QUAT})
    return _obj({"transforms": _array(tf)}, FRAME_TRANSFORMS_SCHEMA_NAME)


def scene_update_schema() -> dict:
    deletion = _obj({"timestamp": _TIME, "type": {"type": "integer", "enum": [0, 1]}, "id": _STR})
    return _obj({"deletions": _array(deletion), "entities": _array(_ENTITY)}, SCENE_UPDATE_SCHEMA_NAME)


def log_schema() -> dict:
    return _obj({"timestamp": _TIME, "level": {"type": "integer", "enum": [0, 1, 2, 3, 4, 5]}, "message": _STR,
                 "name": _STR, "file": _STR, "line": {"type": "integer", "minimum": 0}}, LOG_SCHEMA_NAME)


#: topic -> (schema name, JSON Schema) of the Foxglove topics.
FOXGLOVE_TOPICS: dict[str, tuple[str, dict]] = {
    TF_TOPIC: (FRAME_TRANSFORMS_SCHEMA_NAME, frame_transforms_schema()),
    SCENE_TOPIC: (SCENE_UPDATE_SCHEMA_NAME, scene_update_schema()),
    EVENTS_TOPIC: (LOG_SCHEMA_NAME, log_schema()),
}


def stamp(t_ns: int) -> dict:
    """A Foxglove ``Time`` (``sec``, ``nsec``) of ``t_ns`` >= 0."""
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def log_message(t_ns: int, level: int, message: str, name: str = "pamtwin") -> bytes:
    """A ``foxglove.Log`` message (JSON bytes)."""
    return orjson.dumps({"timestamp": stamp(t_ns), "level": level, "message": message, "name": name,
                         "file": "", "line": 0})


def pressure_rgba(p_pa: float, atmospheric_pa: float, full_scale_pa: float) -> tuple[float, float, float, float]:
    """The renderer's muscle colour at absolute pressure ``p_pa`` (0 gauge blue, supply red)."""
    x = (p_pa - atmospheric_pa) / max(full_scale_pa, 1.0)
    x = 0.0 if not x > 0.0 else (1.0 if x > 1.0 else x)
    lo, hi, f = (LOW_RGBA, MID_RGBA, 2 * x) if x < 0.5 else (MID_RGBA, HIGH_RGBA, 2 * x - 1)
    return tuple(a + (b - a) * f for a, b in zip(lo, hi))


def muscle_lines(paths, sample: Mapping[str, float], widths, atm: float, full: float) -> list[dict]:
    """Each muscle's tendon path as a Foxglove line, coloured and widened by the sample's pressure ``p{k}_pa``
    as rendered videos are (atmospheric where the sample has none)."""
    lines = []
    for k, pts in enumerate(paths):
        p = sample.get(f"p{k + 1}_pa")
        p = atm if p is None or not p == p else p
        x = min(max((p - atm) / max(full, 1.0), 0.0), 1.0)
        width = widths[k] * (WIDTH_SCALE[0] + (WIDTH_SCALE[1] - WIDTH_SCALE[0]) * x)
        lines.append({"type": 0, "pose": {"position": _vec((0, 0, 0)), "orientation": _quat((1, 0, 0, 0))},
                      "thickness": 2 * width, "scale_invariant": False, "points": [_vec(q) for q in pts],
                      "color": _color(pressure_rgba(p, atm, full)), "colors": [], "indices": []})
    return lines


def _vec(v) -> dict:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _quat(q) -> dict:   # MuJoCo order (w, x, y, z)
    return {"x": float(q[1]), "y": float(q[2]), "z": float(q[3]), "w": float(q[0])}


def _color(c) -> dict:
    return {k: round(float(v), 6) for k, v in zip("rgba", c)}   # 6 digits: the model's float32 colours as written


def _entity(frame: str, ident: str, cubes=(), spheres=(), cylinders=(), lines=(), t_ns: int = 0) -> dict:
    return {"timestamp": stamp(t_ns), "frame_id": frame, "id": ident, "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": True, "metadata": [], "arrows": [], "cubes": list(cubes), "spheres": list(spheres),
            "cylinders": list(cylinders), "lines": list(lines), "triangles": [], "texts": [], "models": []}


def _primitive(mujoco, gtype: int, size, pos, q, rgba):
    """A Foxglove primitive (kind, fields) of a MuJoCo geom in a frame, or None for what is not drawn."""
    pose = {"position": _vec(pos), "orientation": _quat(q)}
    col = _color(rgba)
    if gtype == mujoco.mjtGeom.mjGEOM_BOX:
        return "cubes", {"pose": pose, "size": _vec(2 * np.asarray(size[:3])), "color": col}
    if gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
        return "spheres", {"pose": pose, "size": _vec([2 * size[0]] * 3), "color": col}
    if gtype in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE):
        return "cylinders", {"pose": pose, "size": _vec([2 * size[0], 2 * size[0], 2 * size[1]]),
                             "bottom_scale": 1.0, "top_scale": 1.0, "color": col}
    return None   # planes, meshes...: not drawn


class TestbedScene:
    """The 3D view of a testbed model: transforms and scene updates from a sample's fields.

    ``model`` (a ``mujoco.MjModel``) is the compiled model of the twin (``Twin.model``): the hinge is
    its first joint, the arm the body it moves; the muscles are its tendons
    ``muscle_1`` and ``muscle_2``.  ``atmospheric_pa`` and ``full_scale_pa``
    (supply minus atmospheric) set the colour scale of the muscles.
    """

    __test__ = False

    def __init__(self, model, atmospheric_pa: float, full_scale_pa: float):
        import mujoco   # here, not at the top: the log package is read by tools that never step a model
        self.mj = mujoco
        self.model = model
        self.atm, self.full = float(atmospheric_pa), float(full_scale_pa)
        self.data = mujoco.MjData(model)   # private: the kinematics of the drawn angle only
        m, d = model, self.data
        if m.njnt < 1 or m.jnt_type[0] != mujoco.mjtJoint.mjJNT_HINGE:
            raise ValueError("the model's first joint must be the arm's hinge")
        self.arm_body = int(m.jnt_bodyid[0])
        self.axis = np.array(m.jnt_axis[0], float) / np.linalg.norm(m.jnt_axis[0])
        self.qpos_adr = int(m.jnt_qposadr[0])
        d.qpos[:] = m.qpos0
        mujoco.mj_kinematics(m, d)
        self.arm_pos = d.xpos[self.arm_body].copy()
        self.arm_quat = d.xquat[self.arm_body].copy()
        r_arm = d.xmat[self.arm_body].reshape(3, 3).copy()
        payload = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "payload")
        self.payload_geom = -1
        world, arm, pay = {"cubes": [], "spheres": [], "cylinders": []}, {"cubes": [], "spheres": [], "cylinders": []}, None
        ghost = {"cubes": [], "spheres": [], "cylinders": []}
        for g in range(m.ngeom):
            body = int(m.geom_bodyid[g])
            if body == 0:                                   # the floor and the room are not the testbed
                continue
            on_arm = self._descends(body, self.arm_body)
            pos, rot = d.geom_xpos[g].copy(), d.geom_xmat[g].reshape(3, 3).copy()
            if on_arm:                                      # in the arm's frame
                pos, rot = r_arm.T @ (pos - self.arm_pos), r_arm.T @ rot
            q = np.zeros(4)
            mujoco.mju_mat2Quat(q, rot.reshape(-1))
            rgba = m.mat_rgba[m.geom_matid[g]] if m.geom_matid[g] >= 0 else m.geom_rgba[g]
            prim = self._primitive(int(m.geom_type[g]), m.geom_size[g], pos, q, rgba)
            if prim is None:
                continue
            kind, p = prim
            if on_arm and body == payload and payload >= 0:
                pay = (kind, p)
                self.payload_geom = g
                continue
            (arm if on_arm else world)[kind].append(p)
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            if on_arm and name == "link":                   # the ghost: the arm's link, as rendered
                gp = dict(p, color=_color(REF_GHOST_RGBA), size={k: 0.97 * v for k, v in p["size"].items()})
                ghost[kind].append(gp)
        self._payload = pay
        self._static = [_entity(WORLD_FRAME, "testbed.base", **world), _entity(ARM_FRAME, "testbed.arm", **arm),
                        _entity(REFERENCE_FRAME, "testbed.reference", **ghost)]
        self._static_json = b",".join(orjson.dumps(e) for e in self._static)
        self.tendons = [t for t in (mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, n) for n in ("muscle_1", "muscle_2"))
                        if t >= 0]
        self.tendon_width = [float(m.tendon_width[t]) for t in self.tendons]
        self._axis = tuple(float(v) for v in self.axis)
        self._q0 = tuple(float(v) for v in self.arm_quat)
        self._translation = _vec(self.arm_pos)


    def _descends(self, body: int, ancestor: int) -> bool:
        while body > 0:
            if body == ancestor:
                return True
            body = int(self.model.body_parentid[body])
        return False

    def _primitive(self, gtype: int, size, pos, q, rgba):
        return _primitive(self.mj, gtype, size, pos, q, rgba)

    def rotation(self, angle_rad: float) -> tuple[float, float, float, float]:
        """The arm body's orientation (MuJoCo quaternion w, x, y, z) at hinge angle ``angle_rad``:
        its orientation at ``qpos0`` times the turn by ``angle_rad`` about the hinge axis (in plain floats:
        this runs at the rate of ``/tf``)."""
        h = 0.5 * angle_rad
        c, s = math.cos(h), math.sin(h)
        bx, by, bz = self._axis
        w0, x0, y0, z0 = self._q0
        return (w0 * c - s * (x0 * bx + y0 * by + z0 * bz),
                w0 * s * bx + c * x0 + s * (y0 * bz - z0 * by),
                w0 * s * by + c * y0 + s * (z0 * bx - x0 * bz),
                w0 * s * bz + c * z0 + s * (x0 * by - y0 * bx))

    def transforms(self, t_ns: int, angle_rad: float, angle_ref_rad: float) -> bytes:
        """``foxglove.FrameTransforms``: world -> pulley at ``angle_rad``, world -> reference at ``angle_ref_rad``."""
        sec, nsec = divmod(t_ns, 1_000_000_000)
        ts = {"sec": sec, "nsec": nsec}
        if not angle_ref_rad == angle_ref_rad:          # a missing reference: the ghost sits on the arm
            angle_ref_rad = angle_rad
        w, x, y, z = self.rotation(angle_rad)
        wr, xr, yr, zr = self.rotation(angle_ref_rad)
        tr = self._translation
        return orjson.dumps({"transforms": [
            {"timestamp": ts, "parent_frame_id": WORLD_FRAME, "child_frame_id": ARM_FRAME, "translation": tr,
             "rotation": {"x": x, "y": y, "z": z, "w": w}},
            {"timestamp": ts, "parent_frame_id": WORLD_FRAME, "child_frame_id": REFERENCE_FRAME, "translation": tr,
             "rotation": {"x": xr, "y": yr, "z": zr, "w": wr}}]})

    def muscle_paths(self, angle_rad: float) -> list[np.ndarray]:
        """Each muscle's tendon path (points in the world frame) at ``angle_rad``."""
        m, d, mujoco = self.model, self.data, self.mj
        d.qpos[self.qpos_adr] = angle_rad
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_tendon(m, d)
        pts = d.wrap_xpos.reshape(-1, 3)   # one point per wrap object (MuJoCo keeps two per row)
        return [pts[d.ten_wrapadr[t]:d.ten_wrapadr[t] + d.ten_wrapnum[t]].copy() for t in self.tendons]

    def update(self, t_ns: int, sample: Mapping[str, float]) -> bytes:
        """``foxglove.SceneUpdate`` of the testbed at a sample: every entity, the muscles coloured by pressure."""
        angle = sample["angle_rad"]
        lines = []
        if angle == angle:
            lines = muscle_lines(self.muscle_paths(angle), sample, self.tendon_width, self.atm, self.full)
        dyn = [_entity(WORLD_FRAME, "testbed.muscles", lines=lines, t_ns=t_ns)]
        payload = sample.get("payload_kg")
        if self._payload is not None:
            kind, prim = self._payload
            shown = payload is not None and payload == payload and payload > 0
            dyn.append(_entity(ARM_FRAME, "testbed.payload", **({kind: [prim]} if shown else {}), t_ns=t_ns))
        return (b'{"deletions":[],"entities":[' + self._static_json + b"," + b",".join(orjson.dumps(e) for e in dyn)
                + b"]}")


class RobotScene:
    """The 3D view of any robot of the package (a :class:`~pamtwin.robot.RobotSpec` and its compiled model).

    Every body that a joint moves is a frame of its own, named after the body, placed by ``/tf`` at
    its pose in the world (MuJoCo's forward kinematics of the twin's ``qpos`` at the sample's time,
    read through ``qpos()``); its geoms are drawn in that frame, as the model places them.  The
    bodies no joint moves are drawn in ``world``; the world body itself (floor, room) is not.
    The muscles are lines along their tendons' paths, coloured and widened by pressure as the
    renderer does; the payload body's geoms show only while the payload is on.
    """

    __test__ = False

    def __init__(self, model, spec, qpos, atmospheric_pa: float, full_scale_pa: float):
        import mujoco
        self.mj, self.model, self.spec, self.qpos = mujoco, model, spec, qpos
        self.atm, self.full = float(atmospheric_pa), float(full_scale_pa)
        self.data = mujoco.MjData(model)       # private: the kinematics of what is drawn
        m, d = model, self.data
        d.qpos[:] = m.qpos0
        mujoco.mj_kinematics(m, d)
        moving = [False] * m.nbody
        for b in range(1, m.nbody):             # parents come before children in MuJoCo's order
            moving[b] = bool(m.body_jntnum[b]) or moving[int(m.body_parentid[b])]
        self.frames = [b for b in range(1, m.nbody) if moving[b]]
        self._names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"body_{b}" for b in self.frames]
        payload = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, spec.payload_body) if spec.payload_body else -1
        static = {"cubes": [], "spheres": [], "cylinders": []}
        per_body: dict[int, dict] = {b: {"cubes": [], "spheres": [], "cylinders": []} for b in self.frames}
        self._payload = None
        for g in range(m.ngeom):
            body = int(m.geom_bodyid[g])
            if body == 0:
                continue
            if moving[body]:
                pos, q = np.array(m.geom_pos[g]), np.array(m.geom_quat[g])
            else:
                pos = d.geom_xpos[g].copy()
                q = np.zeros(4)
                mujoco.mju_mat2Quat(q, d.geom_xmat[g])
            rgba = m.mat_rgba[m.geom_matid[g]] if m.geom_matid[g] >= 0 else m.geom_rgba[g]
            prim = _primitive(mujoco, int(m.geom_type[g]), m.geom_size[g], pos, q, rgba)
            if prim is None:
                continue
            kind, p = prim
            if body == payload:
                self._payload = (self._names[self.frames.index(body)], kind, p)
                continue
            (per_body[body] if moving[body] else static)[kind].append(p)
        prefix = spec.name
        self._static_json = b",".join(orjson.dumps(e) for e in (
            [_entity(WORLD_FRAME, f"{prefix}.base", **static)]
            + [_entity(n, f"{prefix}.{n}", **per_body[b]) for b, n in zip(self.frames, self._names)]))
        self.tendons = [int(m.actuator_trnid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n), 0])
                        for n in spec.muscles]
        self.tendon_width = [float(m.tendon_width[t]) for t in self.tendons]
        self._prefix = prefix

    def _pose(self) -> None:
        m, d, mujoco = self.model, self.data, self.mj
        d.qpos[:] = self.qpos()
        mujoco.mj_kinematics(m, d)

    def transforms(self, t_ns: int, angle_rad: float = math.nan, angle_ref_rad: float = math.nan) -> bytes:
        """``foxglove.FrameTransforms``: world -> each moving body, at the twin's pose now."""
        self._pose()
        sec, nsec = divmod(t_ns, 1_000_000_000)
        ts = {"sec": sec, "nsec": nsec}
        d = self.data
        return orjson.dumps({"transforms": [
            {"timestamp": ts, "parent_frame_id": WORLD_FRAME, "child_frame_id": n, "translation": _vec(d.xpos[b]),
             "rotation": _quat(d.xquat[b])} for b, n in zip(self.frames, self._names)]})

    def muscle_paths(self) -> list[np.ndarray]:
        """Each muscle's tendon path (world frame) at the pose of the last :meth:`transforms`."""
        m, d, mujoco = self.model, self.data, self.mj
        mujoco.mj_comPos(m, d)
        mujoco.mj_tendon(m, d)
        pts = d.wrap_xpos.reshape(-1, 3)
        return [pts[d.ten_wrapadr[t]:d.ten_wrapadr[t] + d.ten_wrapnum[t]].copy() for t in self.tendons]

    def update(self, t_ns: int, sample: Mapping[str, float]) -> bytes:
        """``foxglove.SceneUpdate``: every entity, the muscles coloured by the sample's pressures."""
        self._pose()
        lines = muscle_lines(self.muscle_paths(), sample, self.tendon_width, self.atm, self.full)
        dyn = [_entity(WORLD_FRAME, f"{self._prefix}.muscles", lines=lines, t_ns=t_ns)]
        if self._payload is not None:
            frame, kind, prim = self._payload
            payload = sample.get("payload_kg")
            shown = payload is not None and payload == payload and payload > 0
            dyn.append(_entity(frame, f"{self._prefix}.payload", **({kind: [prim]} if shown else {}), t_ns=t_ns))
        return (b'{"deletions":[],"entities":[' + self._static_json + b"," + b",".join(orjson.dumps(e) for e in dyn)
                + b"]}")


def scene_for(twin, atmospheric_pa: float, full_scale_pa: float):
    """The 3D view of a twin's logs, as its robot's description says (``view``); None for a model of the user's."""
    spec = twin.robot
    if spec is None:
        return None
    if spec.view == "hinge":
        return TestbedScene(twin.model, atmospheric_pa, full_scale_pa)
    return RobotScene(twin.model, spec, lambda: twin.data.qpos, atmospheric_pa, full_scale_pa)

