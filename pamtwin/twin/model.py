"""Edits of the testbed's MJCF spec: geometry and masses from the parameters, the PAM actuators."""
from __future__ import annotations

import math
from typing import Sequence

import mujoco

from pamtwin.errors import ParameterError
from pamtwin.params import TestbedParams
from pamtwin.physics import mechanics
from pamtwin.twin.kernels import JOINT_FRICTION, nonideal_flags, state_layout

PAM_CLASS = "pam"
#: Rim sites sit this fraction outside the pulley radius so the wrap is well defined.
_RIM_EPS = 1e-4


def pam_actuators(spec: mujoco.MjSpec) -> list[str]:
    """Names of the actuators of the PAM class, in model order."""
    return [act.name for act in spec.actuators if act.classname.name == PAM_CLASS]


def testbed_mechanics(spec: mujoco.MjSpec, p: TestbedParams) -> None:
    """Write the parameter file's geometry and masses into the testbed's MJCF spec.

    The arm body carries arm and pulley lumped by :func:`pamtwin.physics.mechanics.lumped_arm`
    (the payload is a body of its own, see ``Twin.set_payload``).
    """
    a = p.arm
    r = a.pulley_radius_m
    arm = spec.body("arm")
    hinge_z = arm.pos[2]
    stub = r * math.sqrt((1 + _RIM_EPS) ** 2 - 1.0)
    # tangent from the rim site (radius R(1+eps)) meets the pulley acos(1/(1+eps)) before it
    straight = a.length_at_zero_m - r * math.pi / 2 - stub + r * math.acos(1.0 / (1 + _RIM_EPS))
    if straight <= 0.01:
        raise ParameterError(f"arm.length_at_zero_m = {a.length_at_zero_m}: must exceed the pulley wrap "
                             f"pi/2 * R = {r * math.pi / 2:.4f} m by at least 0.01 m")
    spec.geom("pulley").size[0] = r
    for side, name in ((-1.0, "muscle_1"), (1.0, "muscle_2")):
        y = spec.site(f"{name}_rim").pos[1]
        spec.site(f"{name}_rim").pos = [0.0, y, r * (1 + _RIM_EPS)]
        spec.site(f"{name}_anchor").pos = [side * r, y, hinge_z - straight]
        spec.site(f"{name}_side").pos = [side * 1.4 * r * math.sqrt(0.5), y, hinge_z + 1.4 * r * math.sqrt(0.5)]
    lump = mechanics.lumped_arm(a.arm_mass_kg, a.arm_com_m, a.arm_inertia_kg_m2, a.pulley_mass_kg, r)
    i_com = mechanics.inertia_about_com(lump.hinge_inertia_kg_m2, lump.mass_kg, lump.com_distance_m)
    if i_com <= 0:
        raise ParameterError(f"arm.arm_inertia_kg_m2 = {a.arm_inertia_kg_m2}: must be > arm_mass_kg * arm_com_m^2 "
                             f"= {a.arm_mass_kg * a.arm_com_m ** 2:.4g} (inertia about the hinge)")
    arm.explicitinertial = True
    arm.mass = lump.mass_kg
    arm.ipos = [lump.com_distance_m, 0.0, 0.0]
    arm.inertia = [i_com, i_com, i_com]
    link = spec.geom("link")
    link.size[0] = a.arm_length_m / 2
    link.pos[0] = a.arm_length_m / 2
    spec.body("payload").pos[0] = a.payload_distance_m
    spec.site("tip").pos[0] = a.arm_length_m
    j = spec.joint("hinge")
    if a.friction_model == "lugre":
        # the joint's friction is pamtwin.physics.friction's LuGre law on an actuator of its own
        j.damping[0] = 0.0
        j.frictionloss = 0.0
    else:
        j.damping[0] = a.viscous_friction_nm_s_rad
        j.frictionloss = a.coulomb_friction_nm
    j.range = [-a.angle_limit_rad, a.angle_limit_rad]
    spec.option.gravity = [0.0, 0.0, -a.gravity_m_s2]


def configure_pam_actuators(spec: mujoco.MjSpec, names: Sequence[str], p: TestbedParams, affine_bias: bool) -> None:
    """Give the PAM actuators their state size and, with ``affine_bias``, the affine bias the kernels write.

    One state (the polytropic content) per muscle, two where a two-node line
    adds the valve-end pressure; see :mod:`pamtwin.twin.kernels` for the bias.
    """
    ln = p.line
    for act in spec.actuators:
        if act.name not in names:
            continue
        if affine_bias:
            act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
            act.biasprm = [0.0] * len(act.biasprm)
        e = p.muscles[act.name]
        length = ln.tube_length_m if e.tube_length_m is None else e.tube_length_m
        act.actdim = state_layout(ln.model == "two-node" and length > 0, *nonideal_flags(p)).size


def add_joint_friction(spec: mujoco.MjSpec, joint: str, affine_bias: bool) -> None:
    """Add the actuator that carries the joint's LuGre friction torque (its bristle state is its activation).

    No control input (gain 0); its force is the bias the kernels set, as for
    the PAM actuators (affine ``biasprm[0]``, or the bias callback).
    """
    act = spec.add_actuator()
    act.name = JOINT_FRICTION
    act.trntype = mujoco.mjtTrn.mjTRN_JOINT
    act.target = joint
    act.dyntype = mujoco.mjtDyn.mjDYN_USER
    act.actdim = 1
    act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    act.gainprm = [0.0] * len(act.gainprm)
    act.biastype = mujoco.mjtBias.mjBIAS_AFFINE if affine_bias else mujoco.mjtBias.mjBIAS_USER
    act.biasprm = [0.0] * len(act.biasprm)


#: The payload is drawn and weighed as a solid sphere of this radius (m), as the models draw it.
PAYLOAD_RADIUS_M = 0.03


def payload_geoms(model: mujoco.MjModel, body: int) -> list[tuple[int, object]]:
    """The geoms of the payload body with their colours as compiled (shown while a payload is on)."""
    return [(g, model.geom_rgba[g].copy()) for g in range(model.ngeom) if model.geom_bodyid[g] == body]


def set_payload_mass(model: mujoco.MjModel, scratch: mujoco.MjData, body: int, geoms, mass_kg: float,
                     shape: str = "sphere", size_m: float = PAYLOAD_RADIUS_M) -> None:
    """The payload body's mass now (0 = none, a negligible mass), its inertia a solid sphere's of radius
    ``size_m`` (or a solid cube's of half side ``size_m``), its geoms hidden while it is 0; MuJoCo's derived
    constants recomputed with ``mj_setConst`` on ``scratch`` (on a live ``MjData`` it would reset its ``qpos``)."""
    if not (mass_kg >= 0 and math.isfinite(mass_kg)):
        raise ParameterError(f"payload_kg = {mass_kg!r}: must be >= 0")
    mass = max(mass_kg, 1e-6)
    r = size_m
    model.body_mass[body] = mass
    model.body_inertia[body] = [mass * (2 * r) ** 2 / 6 if shape == "cube" else 0.4 * mass * r * r] * 3
    for g, rgba0 in geoms:
        rgba = rgba0.copy()
        rgba[3] = rgba[3] if mass_kg > 0 else 0.0
        model.geom_rgba[g] = rgba
    scratch.qpos[:] = model.qpos0
    mujoco.mj_setConst(model, scratch)
