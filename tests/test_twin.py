"""Twin API: isolation of twins, generic muscle binding, state, payload, tube."""
import math

import mujoco
import numpy as np
import pytest

from pamtwin import ParameterError, Twin, load_params
from pamtwin.params import PROFILES, with_overrides

#: The ideal twin's mechanics (the bench's components: tests/test_bench_physics.py).
P = load_params(PROFILES["ideal"])

THREE_MUSCLES = """
<mujoco model="three">
  <option timestep="0.0005"/>
  <default><default class="pam"><general dyntype="user" gaintype="fixed" gainprm="0" biastype="user" ctrlrange="0 10"/></default></default>
  <worldbody>
    <site name="a1" pos="0 0 0"/><site name="a2" pos="0.1 0 0"/><site name="a3" pos="0.2 0 0"/>
    <body name="slider" pos="0 0 -0.4">
      <joint name="z" type="slide" axis="0 0 1" range="-0.05 0.05" damping="50"/>
      <geom type="box" size="0.15 0.02 0.01" mass="2"/>
      <site name="b1" pos="0 0 0"/><site name="b2" pos="0.1 0 0"/><site name="b3" pos="0.2 0 0"/>
    </body>
  </worldbody>
  <tendon>
    <spatial name="t1"><site site="a1"/><site site="b1"/></spatial>
    <spatial name="t2"><site site="a2"/><site site="b2"/></spatial>
    <spatial name="t3"><site site="a3"/><site site="b3"/></spatial>
  </tendon>
  <actuator>
    <general name="m1" class="pam" tendon="t1"/><general name="m2" class="pam" tendon="t2"/>
    <general name="m3" class="pam" tendon="t3"/>
    <motor name="plain" joint="z"/>
  </actuator>
</mujoco>
"""


def _three(tmp_path, **overrides):
    import yaml
    xml = tmp_path / "three.xml"
    xml.write_text(THREE_MUSCLES)
    raw = yaml.safe_load(open(PROFILES["ideal"]))
    raw["muscles"] = {"m1": {}, "m2": {}, "m3": {}}
    pfile = tmp_path / "three.yaml"
    pfile.write_text(yaml.safe_dump(raw))
    return Twin(pfile, model=xml, overrides=overrides)


def test_second_model_with_three_muscles_gets_the_physics(tmp_path):
    tw = _three(tmp_path)
    assert tw.n_muscles == 3 and tw.is_testbed is False
    tw.reset(angle_rad=0.0, pressures_pa=[4e5, 4e5, 4e5])
    f0 = tw.forces_n()
    assert all(f > 100 for f in f0)
    for _ in range(200):
        tw.step([8.0, 5.0, 2.0])
    p = tw.pressures_pa()
    assert p[0] > 4.5e5 and p[2] < 3.5e5
    # the plain motor is untouched by the PAM hooks
    assert tw.data.actuator_force[3] == 0.0


def test_missing_muscle_entry_is_an_error(tmp_path):
    import yaml
    xml = tmp_path / "three.xml"
    xml.write_text(THREE_MUSCLES)
    raw = yaml.safe_load(open(PROFILES["ideal"]))
    raw["muscles"] = {"m1": {}, "m2": {}}
    pfile = tmp_path / "p.yaml"
    pfile.write_text(yaml.safe_dump(raw))
    with pytest.raises(ParameterError, match="no entry for PAM actuator 'm3'"):
        Twin(pfile, model=xml)


def test_two_twins_in_one_process_do_not_share_physics():
    weak = Twin(P, overrides={"valve.sonic_conductance_m3_s_pa": 0.5e-8})
    strong = Twin(P)
    solo = Twin(P)
    for tw in (weak, strong, solo):
        tw.reset(pressures_pa=[2e5, 2e5])
    for _ in range(200):   # interleaved stepping
        weak.step([8.0, 5.0])
        strong.step([8.0, 5.0])
    for _ in range(200):
        solo.step([8.0, 5.0])
    assert strong.pressures_pa() == solo.pressures_pa()
    assert weak.pressures_pa()[0] < strong.pressures_pa()[0] - 0.5e5


def test_save_and_restore_state_resumes_bit_for_bit():
    tw = Twin(P, overrides={"line.tube_length_m": 3.0})
    tw.reset(angle_rad=0.05, pressures_pa=[3e5, 3.5e5])
    for k in range(300):
        tw.step([5.0 + 2 * math.sin(k / 30), 5.0])
    st = tw.get_state()
    run = lambda: [(tw.step([6.0, 4.0]), tw.angle_rad, *tw.pressures_pa())[1:] for _ in range(300)]  # noqa: E731
    a = run()
    tw.set_state(st)
    b = run()
    assert a == b


def test_payload_change_at_runtime_changes_dynamics_and_keeps_pose():
    tw = Twin(P, overrides={"arm.coulomb_friction_nm": 0.0})
    tw.reset(angle_rad=0.0, pressures_pa=[4e5, 4e5])
    for _ in range(2000):
        tw.step(pressures_pa=[4e5, 4e5])
    before = tw.angle_rad
    tw.schedule_payload(tw.time_s, 2.0)
    tw.step(pressures_pa=[4e5, 4e5])
    assert abs(tw.angle_rad - before) < 1e-3  # no jump in pose from the mass change itself
    for _ in range(3000):
        tw.step(pressures_pa=[4e5, 4e5])
    assert tw.payload_kg == 2.0
    sag = before - tw.angle_rad
    # extra gravity torque / joint stiffness: the arm must sag by a clear amount
    assert sag > math.radians(0.5)
    assert tw.model.body_subtreemass[1] > 3.0


def test_lumped_tube_adds_delay_and_volume():
    """Lumped line, 10 m: nothing of a valve step reaches the muscle before L/c = 29 ms."""
    lumped = {"line.tube_length_m": 10.0, "line.model": "lumped"}
    slow, ref, fast = Twin(P, overrides=lumped), Twin(P, overrides=lumped), Twin(P)
    for tw in (slow, ref, fast):
        tw.reset(pressures_pa=[2e5, 2e5])
    p_slow, p_ref, p_fast = [], [], []
    for _ in range(60):
        slow.step([10.0, 5.0])
        ref.step([5.0, 5.0])
        fast.step([10.0, 5.0])
        p_slow.append(slow.pressures_pa()[0])
        p_ref.append(ref.pressures_pa()[0])
        p_fast.append(fast.pressures_pa()[0])
    delay_steps = int(10.0 / 343.0 / 1e-3)   # 29 control periods
    assert p_slow[:delay_steps - 1] == p_ref[:delay_steps - 1]
    assert p_slow[delay_steps + 2] > p_ref[delay_steps + 2] + 100
    # the tube's volume slows the rise once the flow arrives
    rise_slow = p_slow[delay_steps + 20] - p_ref[delay_steps + 20]
    rise_fast = p_fast[20] - p_fast[0]
    assert rise_slow < 0.8 * rise_fast
    d = slow.params.line.tube_inner_diameter_m
    assert slow.physics.vtube[0] == pytest.approx(math.pi * d ** 2 / 4 * 10.0)


def test_two_node_tube_conserves_gas_and_equalizes():
    """Two-node line, isothermal: closed valves conserve muscle + tube gas; the nodes equalize."""
    # joint damping so the arm comes to rest and the two nodes can equalize within the run
    tw = Twin(P, overrides={"line.tube_length_m": 10.0, "gas.gamma": 1.0, "arm.viscous_friction_nm_s_rad": 1.0})
    assert tw.model.na == 4   # two states per muscle
    tw.reset(pressures_pa=[3e5, 3e5])
    for _ in range(100):
        tw.step([9.0, 1.0])        # fill one side, vent the other
    pa, pm = tw.valve_end_pressures_pa(), tw.pressures_pa()
    assert pa[0] > pm[0] + 1e4 and pa[1] < pm[1] - 1e4   # the valve end leads the muscle
    m0 = sum(tw.gas_mass_kg())
    for _ in range(3000):
        tw.step([5.0, 5.0])
    np.testing.assert_allclose(sum(tw.gas_mass_kg()), m0, rtol=1e-6)
    np.testing.assert_allclose(tw.valve_end_pressures_pa(), tw.pressures_pa(), rtol=1e-4)


def test_tube_flow_law_limits():
    """Laminar at small pressure differences (Hagen-Poiseuille), Blasius turbulent at large ones."""
    tw = Twin(P, overrides={"line.tube_length_m": 10.0})
    ph, ln = tw.physics, tw.params.line
    d, L, mu, rt = ln.tube_inner_diameter_m, 10.0, ln.air_viscosity_pa_s, ph.rt
    pa, pb = 3.0e5 + 1.0, 3.0e5
    q = ph.tube_flow(pa, pb, 0)
    assert q == pytest.approx(math.pi * d ** 4 * (pa * pa - pb * pb) / (256 * mu * L * rt), rel=1e-9)
    re = 4 * q / (math.pi * d * mu)
    assert re < 1190
    pa = 6e5
    q = ph.tube_flow(pa, pb, 0)
    re = 4 * q / (math.pi * d * mu)
    f = 0.3164 * re ** -0.25
    area = math.pi * d * d / 4
    assert pa * pa - pb * pb == pytest.approx(f * L * rt * q * q / (d * area * area), rel=1e-9)
    assert ph.tube_flow(pb, pa, 0) == -q


def test_control_hook_fallback_gives_the_same_trajectory():
    """Forces through the affine bias from the first dyn callback, or through bias callbacks with
    the muscles evaluated in mjcb_control: identical steps."""
    from pamtwin.twin import callbacks

    p = with_overrides(P, {"sim.kernel": "python"})     # the Python kernel's two ways into MuJoCo

    def traj():
        tw = Twin(p)
        tw.reset(angle_rad=0.1, pressures_pa=[3e5, 4e5])
        out = []
        for k in range(300):
            tw.step([5.0 + 2 * math.sin(k / 20), 5.0 - math.sin(k / 30)])
            out.append((tw.angle_rad, *tw.pressures_pa()))
        tw.close()
        return out

    fast = traj()
    assert Twin(p).model.actuator_biastype.tolist() == [int(mujoco.mjtBias.mjBIAS_AFFINE)] * 2   # no bias callback
    saved = callbacks._ORDER
    try:
        callbacks._ORDER = False
        Twin.__init__.__globals__["callbacks"]._install()
        from pamtwin.twin.kernels import PamPhysics
        PamPhysics.eval_in_dyn = False
        original = callbacks.dyn_runs_before_bias
        callbacks.dyn_runs_before_bias = lambda: False
        slow = traj()
        assert Twin(p).model.actuator_biastype.tolist() == [int(mujoco.mjtBias.mjBIAS_USER)] * 2
    finally:
        callbacks.dyn_runs_before_bias = original
        PamPhysics.eval_in_dyn = True
        callbacks._ORDER = saved
        callbacks._install()
    assert fast == slow


def test_readings_after_a_step_match_a_full_forward_pass():
    """The cheap position refresh behind the readings gives what mj_forward gives."""
    tw = Twin(P)
    tw.reset(angle_rad=0.1, pressures_pa=[3e5, 4e5])
    for _ in range(50):
        tw.step([7.0, 3.0])
    fast = (tw.pressures_pa(), tw.lengths_m(), tw.forces_n())
    sens = tw.sensors()                       # runs mj_forward on the same state
    assert fast[1] == [sens["muscle_1_length"], sens["muscle_2_length"]]
    assert fast[0] == pytest.approx([sens["muscle_1_pressure"], sens["muscle_2_pressure"]], rel=1e-14)
    assert fast[2] == pytest.approx([-sens["muscle_1_force"], -sens["muscle_2_force"]], rel=1e-12)
