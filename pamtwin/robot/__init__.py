"""Robot descriptions: ``models/<robot>/robot.yaml``, one per robot, read into a :class:`RobotSpec`.

A robot is a folder (MuJoCo Menagerie's layout): its MJCF (``<robot>.xml``,
the robot alone, and ``scene.xml``, the robot in its room, which the twin
loads), its parameter profiles (``params/<profile>.yaml``), its bundled
scenarios (``scenarios/*.yaml``), a README, and ``robot.yaml``, which says
what the stages need to know of it by name:

* ``joints``: the actuated joints, each with its encoder (an MJCF sensor);
* ``muscles``: each PAM actuator with the joint it drives, its side of the
  antagonistic pair (``a`` shortens as the joint angle grows, ``b`` the
  other) and its pressure sensor's name;
* ``pairs``: per joint, its two muscles and the parameter keys of its pulley
  radius and of the muscle length at zero angle (the values stay in the
  parameter file, their one definition);
* ``payload``: the body that carries the payload, and the frames a viewer
  draws (``frames``: bodies named in ``/tf``);
* ``view``: the log's 3D view (``bodies``: a frame per moving body;
  ``hinge``: one hinge and a ghost at its reference, the testbed's);
* ``code``: the module that holds what cannot be
  data (a robot's kinematics, trajectories and task metrics), or none;
* ``hooks``: which questions of the generic stages (:data:`HOOKS`) the
  robot's own code answers, each ``module:name``.

:func:`load_robot` reads and checks a description once; :func:`robots` finds
every robot folder; :func:`robot_of_scenario` tells which robot a bundled
scenario belongs to.  Indices into a compiled model are resolved from the
names once, by :meth:`RobotSpec.indices`.
"""
from __future__ import annotations

import dataclasses
import functools
import pathlib

from pamtwin.config import build, field, load_yaml, nearest
from pamtwin.errors import ParameterError
from pamtwin.resources import data_path

__all__ = ["JointSpec", "MuscleSpec", "PairSpec", "RobotSpec", "load_robot", "robots", "robot_of_scenario",
           "robot_of_model",
           "ROBOT_FILE"]

#: The description's file name inside a robot's folder.
ROBOT_FILE = "robot.yaml"


@dataclasses.dataclass(frozen=True)
class JointSpec:
    encoder: str | None = field(default=None, doc="the MJCF jointpos sensor that reads it (none: read qpos)")
    label: str = field(default="", doc="a short human name (plots, tables)")


@dataclasses.dataclass(frozen=True)
class MuscleSpec:
    joint: str = field(doc="the joint its pair drives (a key of joints)")
    side: str = field(choices=("a", "b"), doc="a shortens as the joint angle grows; b lengthens")
    sensor: str | None = field(default=None, doc="its pressure sensor's name (the log's p_sensed)")


@dataclasses.dataclass(frozen=True)
class PairSpec:
    a: str = field(doc="the muscle that shortens as the angle grows")
    b: str = field(doc="the muscle that lengthens")
    pulley_radius: str = field(doc="dotted parameter key of the pulley radius (m)")
    length_at_zero: str = field(doc="dotted parameter key of a muscle's length at zero angle (m)")


@dataclasses.dataclass(frozen=True)
class RobotSpec:
    name: str = field(doc="the folder's name")
    model: str = field(doc="the robot's MJCF, relative to its folder")
    scene: str = field(doc="the MJCF the twin loads (the robot in its room)")
    profiles: dict[str, str] = field(doc="profile name -> parameter file, relative to the folder")
    default_profile: str = field(doc="the profile a run uses unless told")
    joints: dict[str, JointSpec] = field(doc="the actuated joints, in the controller's order")
    muscles: dict[str, MuscleSpec] = field(doc="the PAM actuators, in the model's order")
    pairs: dict[str, PairSpec] = field(doc="joint -> its antagonistic pair")
    description: str = field(default="")
    payload_body: str | None = field(default=None, doc="the body whose mass is the payload")
    payload_shape: str = field(choices=("sphere", "cube"), default="sphere", doc="the payload's inertia: a solid one")
    payload_size_m: float = field("m", lo=0, lo_open=True, hi=1, default=0.03,
                                  doc="the payload sphere's radius, or the cube's half side (as MJCF sizes)")
    frames: tuple[str, ...] = field(default=(), doc="bodies drawn in /tf beside the joints' bodies")
    view: str = field(choices=("bodies", "hinge"), default="bodies",
                      doc="the 3D view of its logs: a frame per moving body, or one hinge with its reference ghost")
    code: str | None = field(default=None, doc="the module that holds the robot's own code (kinematics, tasks)")
    hooks: dict[str, str] = field(default={}, doc="a generic stage's question -> the robot's own answer, "
                                                  "module:name (docs/robots.md)")
    folder: pathlib.Path = field(default=pathlib.Path("."), internal=True)

    # ---- paths --------------------------------------------------------------------
    @property
    def scene_path(self) -> pathlib.Path:
        return self.folder / self.scene

    @property
    def model_path(self) -> pathlib.Path:
        return self.folder / self.model

    @property
    def scenarios_dir(self) -> pathlib.Path:
        return self.folder / "scenarios"

    def profile_path(self, profile: str | None = None) -> pathlib.Path:
        """The parameter file of ``profile`` (default: the robot's default profile)."""
        name = profile or self.default_profile
        if name not in self.profiles:
            raise ParameterError(f"--profile {name}: robot {self.name} has the profiles "
                                 f"{', '.join(self.profiles)}{nearest(name, self.profiles)}")
        return self.folder / self.profiles[name]

    def bundled(self) -> dict[str, pathlib.Path]:
        """The robot's bundled scenarios: name -> file."""
        return {p.stem: p for p in sorted(self.scenarios_dir.glob("*.yaml"))}

    # ---- names -----------------------------------------------------------------------
    def indices(self, model) -> "RobotIndices":
        """The names resolved to indices of a compiled ``mujoco.MjModel`` (once; a missing name is an error)."""
        return RobotIndices.of(self, model)


@dataclasses.dataclass(frozen=True)
class RobotIndices:
    """Indices of a robot's named parts in one compiled model."""
    joint_ids: tuple[int, ...]
    qpos_adr: tuple[int, ...]
    dof_adr: tuple[int, ...]
    actuator_ids: tuple[int, ...]
    payload_body: int

    @classmethod
    def of(cls, spec: RobotSpec, model) -> "RobotIndices":
        import mujoco
        obj = mujoco.mjtObj

        def find(kind, name, what):
            i = mujoco.mj_name2id(model, kind, name)
            if i < 0:
                raise ParameterError(f"robot {spec.name}: {what} {name!r} is not in its model")
            return i
        jid = tuple(find(obj.mjOBJ_JOINT, j, "joint") for j in spec.joints)
        act = tuple(find(obj.mjOBJ_ACTUATOR, m, "muscle actuator") for m in spec.muscles)
        body = find(obj.mjOBJ_BODY, spec.payload_body, "payload body") if spec.payload_body else -1
        return cls(jid, tuple(int(model.jnt_qposadr[j]) for j in jid), tuple(int(model.jnt_dofadr[j]) for j in jid),
                   act, body)


#: What a generic stage may ask a robot's own code (``hooks:`` of its ``robot.yaml``; docs/robots.md).
HOOKS = ("nominal_model", "load_scenario", "load_setup", "prepare", "twin_class", "run_task", "format_summary",
         "task_metric_keys", "log_view")


def _check(spec: RobotSpec) -> RobotSpec:
    where = f"{spec.folder / ROBOT_FILE}"
    for hook, target in spec.hooks.items():
        if hook not in HOOKS:
            raise ParameterError(f"{where}: hooks.{hook}: not a stage's question; allowed: {', '.join(HOOKS)}")
        if target.count(":") != 1 or not all(target.split(":")):
            raise ParameterError(f"{where}: hooks.{hook} = {target!r}: must be module:name")
    for m, ms in spec.muscles.items():
        if ms.joint not in spec.joints:
            raise ParameterError(f"{where}: muscles.{m}.joint = {ms.joint!r}: not a joint of the robot "
                                 f"({', '.join(spec.joints)})")
    for j, pair in spec.pairs.items():
        if j not in spec.joints:
            raise ParameterError(f"{where}: pairs.{j}: not a joint of the robot ({', '.join(spec.joints)})")
        for side in ("a", "b"):
            m = getattr(pair, side)
            if m not in spec.muscles or spec.muscles[m].joint != j or spec.muscles[m].side != side:
                raise ParameterError(f"{where}: pairs.{j}.{side} = {m!r}: must be a muscle of joint {j} on side {side}")
    if spec.default_profile not in spec.profiles:
        raise ParameterError(f"{where}: default_profile = {spec.default_profile!r}: must be one of "
                             f"{', '.join(spec.profiles)}")
    for name in (spec.model, spec.scene, *spec.profiles.values()):
        if not (spec.folder / name).is_file():
            raise ParameterError(f"{where}: {name}: no such file in the robot's folder")
    return spec


@functools.lru_cache(maxsize=None)
def _load(folder: pathlib.Path) -> RobotSpec:
    raw = load_yaml(folder / ROBOT_FILE, ParameterError)
    if isinstance(raw, dict):
        raw = dict(raw, name=raw.get("name", folder.name))
    spec = build(RobotSpec, raw, "", ParameterError)
    return _check(dataclasses.replace(spec, folder=folder))


def robots() -> dict[str, RobotSpec]:
    """Every robot folder of the package's models (those with a ``robot.yaml``): name -> description."""
    return dict(_robots(data_path("models")))


@functools.lru_cache(maxsize=None)
def _robots(root: pathlib.Path) -> tuple[tuple[str, RobotSpec], ...]:
    specs = [_load(p.parent.resolve()) for p in sorted(root.glob(f"*/{ROBOT_FILE}"))]
    return tuple((s.name, s) for s in specs)


def robot_of_model(path: str | pathlib.Path) -> RobotSpec | None:
    """The package's robot whose scene (or robot MJCF) is the file ``path``, or None (a model of the user's)."""
    p = pathlib.Path(path).resolve()
    for spec in robots().values():
        if p in (spec.scene_path.resolve(), spec.model_path.resolve()):
            return spec
    return None


def load_robot(name_or_folder: str | pathlib.Path) -> RobotSpec:
    """A robot by name (a folder of the package's models) or by the path of its folder."""
    text = str(name_or_folder)
    table = robots()
    if text in table:
        return table[text]
    folder = pathlib.Path(text)
    if (folder / ROBOT_FILE).is_file():
        return _load(folder.resolve())
    raise ParameterError(f"robot {text!r}: not a robot of the package ({', '.join(table)}) or a folder with "
                         f"{ROBOT_FILE}{nearest(text, table)}")


def robot_of_scenario(name: str) -> RobotSpec | None:
    """The robot whose bundled scenarios hold ``name``, or None."""
    for spec in robots().values():
        if name in spec.bundled():
            return spec
    return None
