"""The Delta's MJCF, written from ``models/delta/params/ideal.yaml``: ``python tools/delta_mjcf.py > models/delta/delta.xml``.

The robot file is generated (and checked in) rather than drawn by hand
because the closed chains must be assembled exactly at the reference pose:
MuJoCo places every body at ``qpos0`` and the forearms' ``connect``
equalities take their anchors on the plate from that pose, so a pose that is
off by a rounding would be a standing constraint violation.
``tests/test_delta.py`` checks that the file is what this module writes.

Layout (see ``pamtwin.robots.delta.kinematics`` for the frame): body ``base``;
per axis ``shoulder_i`` (fixed, x radial, y along the motor axis) holding
the muscle anchors, and ``upper_arm_i`` (hinge about y, angle below the
horizontal, ``ref`` = the axis's mid angle) with the pulley, the upper arm
and the elbow bar; two rods ``rod_i_a``, ``rod_i_b`` per leg on universal
joints (a hinge parallel to the motor axis, then one across the rod), whose
lower ends are tied to the free-floating ``plate`` by ``connect``
equalities: the six rods form the three parallelograms that keep the plate
parallel to the base.  Muscle ``axis_i_a`` (the testbed's muscle 1) shortens
as the angle grows; ``axis_i_b`` lengthens.
"""
from __future__ import annotations

import math
import sys

import numpy as np

from pamtwin.robots.delta.kinematics import forward
from pamtwin.robots.delta.params import AXES, DeltaSetup, load_delta

#: rim sites sit this fraction outside the pulley radius so the wrap is well defined (as the testbed's)
RIM_EPS = 1e-4
PULLEY_WIDTH_M = 0.02
ROD_RADIUS_M = 0.005
MUSCLE_OFFSET_M = 0.015   # each muscle's offset along the motor axis, as the testbed's


def _f(x: float) -> str:
    s = f"{x:.10g}"
    return "0" if s in ("-0", "0") else s


def _v(v) -> str:
    return " ".join(_f(float(x)) for x in v)


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    w = math.sqrt(max(0.0, 1 + r[0, 0] + r[1, 1] + r[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1 + r[0, 0] - r[1, 1] - r[2, 2])) / 2, r[2, 1] - r[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1 - r[0, 0] + r[1, 1] - r[2, 2])) / 2, r[0, 2] - r[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1 - r[0, 0] - r[1, 1] + r[2, 2])) / 2, r[1, 0] - r[0, 1])
    q = np.array([w, x, y, z])
    return q / np.linalg.norm(q)


def home_plate_m(s: DeltaSetup) -> np.ndarray:
    """Plate centre (base frame) with every axis at its mid angle: the reference pose."""
    return forward(s.delta.kinematics(), np.array([s.delta.axis(k).mid_angle_rad for k in range(3)]))


def upper_arm_inertial(s: DeltaSetup, k: int) -> tuple[float, float, np.ndarray]:
    """(mass, centre-of-mass distance along the arm, diagonal inertia about the centre of mass) of
    the upper arm body: pulley (solid disc), upper arm (uniform rod) and elbow bar (a point)."""
    m, g, ax = s.delta.masses, s.delta.geometry, s.delta.axis(k)
    rho, la, w = ax.pulley_radius_m, g.upper_arm_m, PULLEY_WIDTH_M
    mp, ma, me = m.pulley_kg, m.upper_arm_kg, m.elbow_kg
    mass = mp + ma + me
    c = (ma * la / 2 + me * la) / mass
    shift = ma * (la / 2 - c) ** 2 + me * (la - c) ** 2 + mp * c * c
    disc_across = mp * (3 * rho * rho + w * w) / 12
    ixx = disc_across
    iyy = mp * rho * rho / 2 + ma * la * la / 12 + shift
    izz = disc_across + ma * la * la / 12 + shift
    return mass, c, np.array([ixx, iyy, izz])


def robot_xml(s: DeltaSetup) -> str:
    d = s.delta
    g, m, c = d.geometry, d.masses, d.constraint
    kin = d.kinematics()
    p_home = home_plate_m(s)
    L0 = s.params.arm.length_at_zero_m
    h = g.rod_spacing_m / 2
    out = [f"""<!--
  A rotary Delta (Clavel) robot driven by pneumatic artificial muscles: three
  axes, each a pulley pulled by an antagonistic pair of FESTO MAS-20-450N
  muscles through its own MPYE valve, as on the 1-DOF testbed (models/testbed/testbed.xml).
  The robot alone; scene.xml adds the floor, the lights, the fixed
  cameras and the work table.

  Generated from params/ideal.yaml by `python tools/delta_mjcf.py` (do not edit by
  hand: tests/test_delta.py checks that this file is what it writes).  Frame
  and conventions: pamtwin/robots/delta/kinematics.py.  Each axis's joint angle is the
  upper arm's angle below the horizontal; its `ref` is the axis's mid angle,
  where both muscles are {L0} m long, so qpos0 is the assembled reference
  pose (the `home` keyframe).  Parallelograms: two rods per leg on universal
  joints at the elbow, tied to the free plate by `connect` equalities (six
  ball joints on the plate side), which keep the plate parallel to the base.
  Actuators of class "pam" get the pneumatic physics from pamtwin.Twin.
-->
<mujoco model="pam_delta">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(s.params.sim.physics_dt_s)}" integrator="Euler" gravity="0 0 -{_f(s.params.arm.gravity_m_s2)}"/>

  <asset>
    <material name="frame" rgba="0.25 0.27 0.30 1"/>
    <material name="aluminium" rgba="0.78 0.80 0.83 1" specular="0.6" shininess="0.6"/>
    <material name="pulley" rgba="0.35 0.38 0.42 1" specular="0.5"/>
    <material name="rod" rgba="0.15 0.15 0.17 1"/>
    <material name="plate" rgba="0.70 0.72 0.75 1" specular="0.5"/>
    <material name="payload" rgba="0.80 0.45 0.15 1"/>
  </asset>

  <default>
    <default class="delta">
      <!-- visual geometry only: nothing collides, the stops are the joints' ranges -->
      <geom contype="0" conaffinity="0"/>
      <site size="0.004" rgba="0.9 0.2 0.2 0.6" group="4"/>
      <default class="frame">
        <geom material="frame"/>
      </default>
      <default class="aluminium">
        <geom material="aluminium"/>
      </default>
      <default class="axis">
        <!-- mechanical stops as stiff as the testbed's -->
        <joint type="hinge" axis="0 1 0" solreflimit="0.002 1"/>
      </default>
      <default class="rod">
        <joint type="hinge" limited="false" damping="0"/>
        <geom type="capsule" size="{_f(ROD_RADIUS_M)}" material="rod"/>
      </default>
      <default class="pam">
        <!-- gas content is the activation (dyntype user), force is the bias (biastype user) -->
        <general dyntype="user" gaintype="fixed" gainprm="0" biastype="user" ctrlrange="0 10"/>
      </default>
      <default class="muscle">
        <tendon width="0.010" rgba="0.15 0.35 0.85 1"/>
      </default>
      <default class="forearm">
        <equality solref="{_f(c.timeconst_s)} {_f(c.dampratio)}" solimp="{_f(c.impedance)} {_f(c.impedance)} 0.001 0.5 2"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 {_f(g.base_height_m)}" childclass="delta">
      <geom name="base_plate" class="frame" type="cylinder" size="{_f(g.base_radius_m + 0.06)} 0.01" pos="0 0 0.02"/>
"""]
    tendons, actuators, sensors, eqs = [], [], [], []
    for k, ax_name in enumerate(AXES):
        ax = d.axis(k)
        n = k + 1
        phi = kin.azimuths_rad[k]
        rho, thm, lim = ax.pulley_radius_m, ax.mid_angle_rad, ax.angle_limit_rad
        a_pos = g.base_radius_m * kin.radial[k]
        stub = rho * math.sqrt((1 + RIM_EPS) ** 2 - 1.0)
        straight = L0 - rho * math.pi / 2 - stub + rho * math.acos(1.0 / (1 + RIM_EPS))
        mass, com, inertia = upper_arm_inertial(s, k)
        r_up = _rz(phi) @ _ry(thm)
        b_home = a_pos + g.upper_arm_m * (math.cos(thm) * kin.radial[k] - math.sin(thm) * np.array([0, 0, 1.0]))
        d_world = p_home + g.plate_radius_m * kin.radial[k] - b_home
        d_loc = r_up.T @ d_world
        z_r = d_loc / np.linalg.norm(d_loc)
        x_r = np.array([0.0, 1.0, 0.0])
        y_r = np.cross(z_r, x_r)
        q_rod = _quat(np.column_stack([x_r, y_r, z_r]))
        rim = rho * (1 + RIM_EPS)
        side = 1.4 * rho * math.sqrt(0.5)
        out.append(f"""
      <body name="shoulder_{n}" pos="{_v(a_pos)}" quat="{_v(_quat(_rz(phi)))}">
        <geom name="housing_{n}" class="frame" type="box" size="0.03 0.045 0.03" pos="0 0 0.05"/>
        <geom name="muscle_frame_{n}" class="frame" type="box" size="0.07 0.01 0.006" pos="0 0 {_f(straight + 0.006)}"/>
        <site name="{ax_name}_a_anchor" pos="{_v([-rho, -MUSCLE_OFFSET_M, straight])}"/>
        <site name="{ax_name}_b_anchor" pos="{_v([rho, MUSCLE_OFFSET_M, straight])}"/>
        <site name="{ax_name}_a_side" pos="{_v([-side, -MUSCLE_OFFSET_M, -side])}"/>
        <site name="{ax_name}_b_side" pos="{_v([side, MUSCLE_OFFSET_M, -side])}"/>
        <body name="upper_arm_{n}" quat="{_v(_quat(_ry(thm)))}">
          <joint name="{ax_name}" class="axis" ref="{_f(thm)}" range="{_f(thm - lim)} {_f(thm + lim)}" damping="{_f(ax.viscous_friction_nm_s_rad)}" frictionloss="{_f(ax.coulomb_friction_nm)}"/>
          <inertial pos="{_f(com)} 0 0" mass="{_f(mass)}" diaginertia="{_v(inertia)}"/>
          <geom name="pulley_{n}" type="cylinder" size="{_f(rho)} {_f(PULLEY_WIDTH_M / 2 + 0.02)}" zaxis="0 1 0" material="pulley"/>
          <geom name="upper_arm_{n}" class="aluminium" type="capsule" size="0.008" fromto="0 0 0 {_f(g.upper_arm_m)} 0 0"/>
          <geom name="elbow_bar_{n}" class="aluminium" type="capsule" size="0.006" fromto="{_f(g.upper_arm_m)} {_f(-h)} 0 {_f(g.upper_arm_m)} {_f(h)} 0"/>
          <site name="{ax_name}_a_rim" pos="{_v(_ry(-thm) @ np.array([0, -MUSCLE_OFFSET_M, -rim]))}"/>
          <site name="{ax_name}_b_rim" pos="{_v(_ry(-thm) @ np.array([0, MUSCLE_OFFSET_M, -rim]))}"/>
          <site name="elbow_{n}" pos="{_f(g.upper_arm_m)} 0 0"/>""")
        for j, sgn in (("a", -1.0), ("b", 1.0)):
            out.append(f"""
          <body name="rod_{n}_{j}" childclass="rod" pos="{_f(g.upper_arm_m)} {_f(sgn * h)} 0" quat="{_v(q_rod)}">
            <joint name="rod_{n}_{j}_pin" axis="1 0 0"/>
            <joint name="rod_{n}_{j}_swing" axis="0 1 0"/>
            <inertial pos="0 0 {_f(g.forearm_m / 2)}" mass="{_f(m.forearm_rod_kg)}" diaginertia="{_v([m.forearm_rod_kg * g.forearm_m ** 2 / 12] * 2 + [m.forearm_rod_kg * ROD_RADIUS_M ** 2 / 2])}"/>
            <geom name="rod_{n}_{j}" fromto="0 0 0 0 0 {_f(g.forearm_m)}"/>
            <site name="rod_{n}_{j}_end" pos="0 0 {_f(g.forearm_m)}"/>
          </body>""")
            eqs.append(f'    <connect name="rod_{n}_{j}" class="forearm" body1="rod_{n}_{j}" body2="plate" anchor="0 0 {_f(g.forearm_m)}"/>')
        out.append("""
        </body>
      </body>""")
        for j in ("a", "b"):
            mname = f"{ax_name}_{j}"
            tendons.append(f"""    <spatial name="{mname}" class="muscle">
      <site site="{mname}_anchor"/>
      <geom geom="pulley_{n}" sidesite="{mname}_side"/>
      <site site="{mname}_rim"/>
    </spatial>""")
            actuators.append(f'    <general name="{mname}" class="pam" tendon="{mname}"/>')
            sensors.append(f'    <actuatorpos name="{mname}_length" actuator="{mname}"/>\n'
                           f'    <actuatorfrc name="{mname}_force" actuator="{mname}"/>\n'
                           f'    <user name="{mname}_pressure" dim="1" needstage="pos" datatype="real" objtype="actuator" objname="{mname}"/>')
        sensors.insert(len(sensors) - 2, f'    <jointpos name="{ax_name}_angle" joint="{ax_name}"/>\n'
                                         f'    <jointvel name="{ax_name}_velocity" joint="{ax_name}"/>')
    plate_world = p_home + np.array([0, 0, g.base_height_m])
    att = "".join(f'\n      <site name="plate_{k + 1}_{j}" pos="{_v(g.plate_radius_m * kin.radial[k] + sgn * h * kin.tangent[k])}"/>'
                  for k in range(3) for j, sgn in (("a", -1.0), ("b", 1.0)))
    out.append(f"""
    </body>

    <body name="plate" pos="{_v(plate_world)}" childclass="delta">
      <freejoint name="plate"/>
      <inertial pos="0 0 0" mass="{_f(m.plate_kg)}" diaginertia="{_v([m.plate_kg * (g.plate_radius_m + 0.01) ** 2 / 4] * 2 + [m.plate_kg * (g.plate_radius_m + 0.01) ** 2 / 2])}"/>
      <geom name="plate" type="cylinder" size="{_f(g.plate_radius_m + 0.01)} 0.006" material="plate"/>
      <geom name="suction_cup" class="frame" type="cylinder" size="0.008 0.015" pos="0 0 -0.021"/>
      <site name="plate_center" pos="0 0 0"/>{att}
      <camera name="track" mode="track" pos="0 -0.9 0.15" xyaxes="1 0 0 0 0 1" fovy="45"/>
      <body name="payload" pos="0 0 -0.056">
        <!-- no payload by default; the Delta twin sets the mass (and hides the box when it is 0) -->
        <inertial pos="0 0 0" mass="0.000001" diaginertia="1e-10 1e-10 1e-10"/>
        <geom name="payload" type="box" size="0.02 0.02 0.02" material="payload"/>
      </body>
    </body>
  </worldbody>

  <equality>
""" + "\n".join(eqs) + """
  </equality>

  <tendon>
""" + "\n".join(tendons) + """
  </tendon>

  <actuator>
""" + "\n".join(actuators) + """
  </actuator>

  <sensor>
""" + "\n".join(sensors) + f"""
    <framepos name="plate_pos" objtype="site" objname="plate_center"/>
    <framequat name="plate_quat" objtype="site" objname="plate_center"/>
  </sensor>

  <keyframe>
    <!-- every axis at its mid angle, valves closed; the Delta twin sets the pressures -->
    <key name="home" qpos="{_v(_home_qpos(s, plate_world))}" ctrl="{_v([s.params.valve.closed_voltage_v] * 6)}"/>
  </keyframe>
</mujoco>
""")
    return "".join(out)


def _home_qpos(s: DeltaSetup, plate_world: np.ndarray) -> list[float]:
    q: list[float] = []
    for k in range(3):
        q += [s.delta.axis(k).mid_angle_rad] + [0.0] * 4
    return q + list(plate_world) + [1.0, 0.0, 0.0, 0.0]


def main() -> int:
    sys.stdout.write(robot_xml(load_delta()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
