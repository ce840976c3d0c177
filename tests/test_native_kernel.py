"""The native PAM kernel (pamtwin.twin.native, C) against the Python kernel (pamtwin.twin.kernels).

The Python kernel is pinned to the laws of pamtwin.physics by test_kernels.py
and test_bench_physics.py; here the C kernel is pinned to the Python kernel:
the same random states (every law and branch: both profiles, both valve
models, the line lumped and two-node, tube on and off, prescribed pressures)
written into a Python and a native twin of the same parameters, one forward
pass each, and every state rate, actuator force and sensor reading compared.
The bound is 1e-12 relative; the C is a line-by-line port evaluated with the
same libm and no fused multiply-adds, so it is met with equality (the test
also reports the largest difference it saw).  Then whole runs, open and
closed loop; the model's bytes across stepping; and two MjData of one model
stepping on two threads.
"""
import math
import os
import subprocess
import sys
import threading

import mujoco
import numpy as np
import pytest

from pamtwin import Twin, load_params
from pamtwin.params import PROFILES
from pamtwin.twin import native

pytestmark = pytest.mark.skipif(not native.available(),
                                reason=f"the native kernel cannot be built here: {native.why()}")

REL = 1e-12
N = 150
IDEAL = load_params(PROFILES["ideal"])
BENCH = load_params(PROFILES["bench"])
TUBE = {"line.tube_length_m": 10.0}

CONFIGS = {
    # the ideal profile: the valve models, the line models, the volume law with every coefficient
    "ideal": (IDEAL, {}),
    "ideal-poly": (IDEAL, {"valve.model": "polynomial"}),
    "ideal-lumped": (IDEAL, {"line.model": "lumped", **TUBE}),
    "ideal-two-node": (IDEAL, {"line.model": "two-node", **TUBE}),
    "ideal-poly-two-node": (IDEAL, {"valve.model": "polynomial", "line.model": "two-node", **TUBE}),
    "ideal-full-volume-law": (IDEAL, {"valve.model": "polynomial",
                                      "muscle.volume_coeffs": [2.0e-5, 1.9e-3, 1.5e-4, -8.0e-3]}),
    # the bench profile: every non-ideality on, then each configuration the kernel branches on
    "bench": (BENCH, {}),
    "bench-two-node": (BENCH, {"line.model": "two-node", **TUBE}),
    "bench-two-node-sensor-at-valve": (BENCH, {"line.model": "two-node", "line.pressure_sensor": "valve", **TUBE}),
    "bench-lumped": (BENCH, {"line.model": "lumped", **TUBE}),
    "bench-linear-opening": (BENCH, {"valve.opening_curve_v": [], "valve.opening_curve": []}),
    "bench-no-spool-no-leak": (BENCH, {"valve.spool_bandwidth_hz": 0.0, "valve.leak_conductance_m3_s_pa": 0.0}),
    "bench-eq6-rigid-engine-friction": (BENCH, {"muscle.force_law": "eq6", "tendon.stiffness_n_m": 0.0,
                                                "arm.friction_model": "engine",
                                                "muscles.muscle_1.force_gain": 1.0,
                                                "muscles.muscle_2.force_gain": 1.0,
                                                "muscles.muscle_1.force_length_offset_m": 0.0,
                                                "muscles.muscle_2.force_length_offset_m": 0.0}),
    "bench-no-braid-no-sensor-lag": (BENCH, {"muscle.friction_n": 0.0, "muscle.friction_n_per_pa": 0.0,
                                             "sensors.pressure_time_constant_s": 0.0}),
    "bench-tolerances": (BENCH, {"muscles.muscle_1.pressure_offset_pa": 800.0,
                                 "muscles.muscle_2.length_offset_m": 0.002}),
}


def _pair(name):
    params, over = CONFIGS[name]
    py = Twin(params, overrides={**over, "sim.kernel": "python"})
    nat = Twin(params, overrides={**over, "sim.kernel": "native"})
    assert (py.kernel, nat.kernel) == ("python", "native")
    return py, nat


def _close(a, b):
    """Relative agreement to REL, elementwise; returns the largest relative difference."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    scale = np.maximum(np.abs(a), np.abs(b))
    diff = np.abs(a - b)
    rel = np.where(scale > 0, diff / np.where(scale > 0, scale, 1.0), 0.0)
    assert np.all((rel <= REL) | (diff == 0)), f"largest relative difference {rel.max():.3g}"
    return float(rel.max()) if rel.size else 0.0


def _random_state(tw, rng, prescribed):
    """A random state of the twin: arm, every muscle's whole activation block, the valve commands.

    Drawn over and past the working ranges so that every branch of the laws is taken: pressures
    below the exhaust and above the supply and exactly at either port, the valve exactly closed,
    saturated or beyond its range, a muscle length rate of exactly 0 or tiny, a slack cable.
    """
    ph, p, m, d = tw.physics, tw.params, tw.model, tw.data
    p0, ps = p.gas.atmospheric_pa, p.valve.supply_pa
    mujoco.mj_resetData(m, d)
    d.qpos[0] = rng.uniform(-0.6, 0.6)
    pick = rng.random()
    d.qvel[0] = 0.0 if pick < 0.1 else (rng.uniform(-1e-11, 1e-11) if pick < 0.2 else rng.uniform(-4.0, 4.0))
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    mujoco.mj_tendon(m, d)
    mujoco.mj_transmission(m, d)

    def pressure():
        r = rng.random()
        if r < 0.08:
            return p0
        if r < 0.16:
            return ps
        if r < 0.24:          # within the valve's laminar end of a port
            return (p0 if r < 0.2 else ps) * (1.0 + rng.uniform(-5e-4, 5e-4))
        return rng.uniform(0.8 * p0, 1.1 * ps)
    cmds = []
    for k, i in enumerate(ph.ids):
        lay, a = ph.layout[k], ph.actadr[k]
        r = rng.random()
        d.ctrl[i] = 5.0 if r < 0.1 else (0.0 if r < 0.15 else (10.0 if r < 0.2 else (
            rng.uniform(-1.0, 0.0) if r < 0.23 else (rng.uniform(10.0, 11.0) if r < 0.26 else rng.uniform(0, 10)))))
        path = float(d.actuator_length[i]) - ph.offset[k]
        s = path + (rng.uniform(-3e-4, 2e-4) if lay.length >= 0 else 0.0)
        if lay.length >= 0:
            d.act[a + lay.length] = s
        d.act[a] = ph.content(pressure(), s, k)
        if lay.node >= 0:
            d.act[a + lay.node] = pressure()
        if lay.spool >= 0:
            d.act[a + lay.spool] = rng.uniform(-0.5, 10.5) if rng.random() > 0.1 else 5.0
            d.act[a + lay.spool + 1] = rng.uniform(-800, 800)
        if lay.sensor >= 0:
            d.act[a + lay.sensor] = rng.uniform(p0, ps)
        if lay.braid >= 0:
            d.act[a + lay.braid] = rng.uniform(-20, 20)
        cmds.append(rng.uniform(0.9 * p0, ps) if prescribed else None)
    if ph.lugre:
        d.act[ph.jf_adr] = rng.uniform(-2e-4, 2e-4)
    return d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.ctrl.copy(), cmds


def _load(tw, state):
    qpos, qvel, act, ctrl, cmds = state
    d = tw.data
    mujoco.mj_resetData(tw.model, d)
    d.qpos[:], d.qvel[:], d.act[:], d.ctrl[:] = qpos, qvel, act, ctrl
    tw.physics.p_cmd = list(cmds)


def _branches(tw):
    """Which branches of the valve, tube, tendon and friction laws the twin's current state takes."""
    ph, d = tw.physics, tw.data
    seen = set()
    act = d.act.tolist()
    for k, i in enumerate(ph.ids):
        lay, a = ph.layout[k], ph.actadr[k]
        p = ph.pressure_k(d, k)
        pv = act[a + lay.node] if lay.node >= 0 else p
        for port in (ph.p0, ph.ps):
            lo, hi = min(pv, port), max(pv, port)
            r = lo / hi if hi > 0 else 1.0
            seen.add("port" if pv == port else ("choked" if r <= ph.b else ("laminar" if r >= ph.r_lam else "subsonic")))
        if lay.node >= 0 and pv != p:
            x = abs(pv * pv - p * p)
            seen.add("tube-laminar" if x / ph.k_lam[k] < (x / ph.k_turb[k]) ** (4 / 7) else "tube-turbulent")
        if ph.p_cmd[k] is not None:
            seen.add("prescribed")
        if lay.length >= 0:
            _, s, sdot, t, _ = ph.muscle_state(act, float(d.actuator_length[i]) - ph.offset[k],
                                               float(d.actuator_velocity[i]), k)
            seen.add("taut" if t > 0 else "slack")
        if float(d.actuator_velocity[i]) == 0.0:
            seen.add("still")
    return seen


EXPECTED_BRANCHES = {
    "ideal": {"port", "choked", "subsonic", "laminar"},
    "ideal-two-node": {"port", "choked", "subsonic", "laminar", "tube-laminar", "tube-turbulent"},
    "ideal-poly-two-node": {"tube-laminar", "tube-turbulent"},
    "bench": {"port", "choked", "subsonic", "laminar", "taut", "slack", "still"},
    "bench-two-node": {"port", "choked", "subsonic", "laminar", "tube-laminar", "tube-turbulent", "taut", "slack"},
}
MAX_SEEN: dict = {}


@pytest.mark.parametrize("prescribed", [False, True], ids=["valves", "prescribed-pressure"])
@pytest.mark.parametrize("name", list(CONFIGS))
def test_native_kernel_is_the_python_kernel_at_random_states(name, prescribed):
    """One forward pass at the same random state: every state rate, actuator force and sensor reading."""
    py, nat = _pair(name)
    assert (nat._period is not None) == ("lumped" not in name)      # the readout in C where there is a C period
    rng = np.random.default_rng(7 + 2 * list(CONFIGS).index(name) + prescribed)
    worst, seen = 0.0, set()
    for _ in range(N):
        state = _random_state(py, rng, prescribed)
        for tw in (py, nat):
            _load(tw, state)
            mujoco.mj_forward(tw.model, tw.data)
        seen |= _branches(py)
        for field in ("act_dot", "actuator_force", "sensordata", "qacc"):
            worst = max(worst, _close(getattr(py.data, field), getattr(nat.data, field)))
        # what the twin reads between control periods: its readout (in C on the native twin with a C period,
        # pam_readout) and its sensors, the same bits
        for tw in (py, nat):
            tw._cache = None     # the state was written behind the twins' backs: read it afresh
        assert nat.readout() == py.readout()
        assert py.sensor_pressures_pa() == nat.sensor_pressures_pa()
    if not prescribed and name in EXPECTED_BRANCHES:
        assert EXPECTED_BRANCHES[name] <= seen, f"branches not taken: {EXPECTED_BRANCHES[name] - seen}"
    if prescribed:
        assert "prescribed" in seen
    MAX_SEEN[(name, prescribed)] = worst
    py.close()
    nat.close()


@pytest.mark.parametrize("name", ["ideal", "ideal-two-node", "bench", "bench-two-node"])
def test_an_empty_muscle_has_no_rate_and_no_force(name):
    """p <= 0 (an unphysical state the twin's checks stop at): every rate and the force are 0.

    The ideal Python kernel leaves there the valve-end node's rate and the affine bias at their
    previous values (it returns before setting them); the native kernel sets them to 0, as the
    Python kernel's bench path and its bias-callback path do.  So only the content rate and the
    native force are compared with the Python kernel here.
    """
    py, nat = _pair(name)
    state = _random_state(py, np.random.default_rng(1), False)
    state[2][py.physics.actadr[0]] = 0.0
    for tw in (py, nat):
        _load(tw, state)
        mujoco.mj_forward(tw.model, tw.data)
    ph = nat.physics
    lay, a, i = ph.layout[0], ph.actadr[0], ph.ids[0]
    assert list(nat.data.act_dot[a:a + lay.size]) == [0.0] * lay.size
    assert float(nat.data.actuator_force[i]) == 0.0
    assert float(py.data.act_dot[a]) == 0.0
    _close(py.data.act_dot[ph.actadr[1]:], nat.data.act_dot[ph.actadr[1]:])    # the other muscle as before


def _open_loop(tw, prescribed=False):
    tw.reset(angle_rad=0.05, pressures_pa=[3e5, 4e5])
    rows = []
    for k in range(600):
        if prescribed:
            tw.step(pressures_pa=[2.5e5 + 1.5e5 * math.sin(k / 30), 4e5 - 1.5e5 * math.sin(k / 45)])
        else:
            tw.step([5.0 + 2.5 * math.sin(k / 25), 5.0 - 2.5 * math.cos(k / 40)])
        rows.append((tw.angle_rad, tw.velocity_rad_s, *tw.pressures_pa(), *tw.forces_n(), *tw.sensor_pressures_pa(),
                     *tw.data.act))
    return np.array(rows)


@pytest.mark.parametrize("prescribed", [False, True], ids=["valves", "prescribed-pressure"])
@pytest.mark.parametrize("name", ["ideal", "ideal-poly-two-node", "ideal-lumped", "bench", "bench-two-node"])
def test_open_loop_runs_agree(name, prescribed):
    py, nat = _pair(name)
    a, b = _open_loop(py, prescribed), _open_loop(nat, prescribed)
    _close(a, b)
    assert np.array_equal(a, b)     # the same operations on the same inputs: the same bits, step after step


@pytest.mark.parametrize("profile", ["ideal", "bench"])
def test_closed_loop_runs_agree(profile):
    from pamtwin.run.loop import run_scenario
    from pamtwin.run.scenario import load_scenario
    sc = load_scenario("square-4bar", duration_s=1.0)
    runs = {}
    for kernel in ("python", "native"):
        samples = []
        run_scenario(sc, None, params=load_params(PROFILES[profile], {"sim.kernel": kernel}), progress=False,
                     on_sample=lambda s: samples.append(dict(s)))
        runs[kernel] = samples
    assert len(runs["python"]) == len(runs["native"]) == 1000
    keys = [k for k, v in runs["python"][0].items() if isinstance(v, (int, float))]
    assert "angle_rad" in keys or len(keys) > 3
    a = np.array([[s[k] for k in keys] for s in runs["python"]], float)
    b = np.array([[s[k] for k in keys] for s in runs["native"]], float)
    _close(a, b)


def _model_bytes(m):
    buf = np.zeros(mujoco.mj_sizeModel(m), np.uint8)
    mujoco.mj_saveModel(m, None, buf)
    return buf


@pytest.mark.parametrize("profile", ["ideal", "bench"])
def test_stepping_never_writes_the_model(profile):
    """The model's bytes (mj_saveModel: every array and option) are the same after stepping natively,
    through the twin and through a second MjData; the Python kernel, for contrast, writes its biasprm."""
    py, nat = _pair(profile)
    for tw in (py, nat):
        tw.reset(angle_rad=0.1, pressures_pa=[3e5, 4e5])
    before = _model_bytes(nat.model)
    _open_loop(nat)
    other = mujoco.MjData(nat.model)
    other.qpos[0] = -0.2
    other.ctrl[:2] = [7.0, 3.0]
    mujoco.mj_step(nat.model, other, 200)
    mujoco.mj_forward(nat.model, other)
    assert np.array_equal(before, _model_bytes(nat.model))
    if int(py.model.actuator_biastype[py.physics.ids[0]]) == int(mujoco.mjtBias.mjBIAS_AFFINE):
        b = _model_bytes(py.model)
        _open_loop(py)
        assert not np.array_equal(b, _model_bytes(py.model))


def _run_data(m, d, cmds, n, out, key, udadr):
    rows = []
    for k in range(n):
        for j, c in enumerate(cmds):          # a prescribed pressure per simulation, in its own userdata
            d.userdata[udadr + j] = 1.0
            d.userdata[udadr + len(cmds) + j] = c + 5e4 * math.sin(k / 2)
        mujoco.mj_step(m, d, 40)              # long calls: mj_step releases the GIL, so the threads overlap
        rows.append(np.concatenate([d.qpos, d.qvel, d.act, d.actuator_force]))
    out[key] = np.array(rows)


@pytest.mark.parametrize("profile", ["ideal", "bench"])
def test_two_mjdata_of_one_model_on_two_threads_give_the_sequential_results(profile):
    tw = Twin(PROFILES[profile], overrides={"sim.kernel": "native"})
    m, udadr = tw.model, tw.physics.udadr
    inits = {"a": (0.2, [2.5e5, 4.5e5]), "b": (-0.3, [5e5, 2e5])}

    def fresh(key):
        """A new MjData of the twin's model in the state the twin resets to."""
        tw.reset(angle_rad=inits[key][0], pressures_pa=inits[key][1])
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, tw.data, state, spec)
        d = mujoco.MjData(m)
        mujoco.mj_setState(m, d, state, spec)
        return d
    seq: dict = {}
    for key in inits:
        _run_data(m, fresh(key), inits[key][1], 150, seq, key, udadr)
    par: dict = {}
    datas = {key: fresh(key) for key in inits}
    threads = [threading.Thread(target=_run_data, args=(m, datas[key], inits[key][1], 150, par, key, udadr))
               for key in inits]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for key in inits:
        assert np.array_equal(par[key], seq[key])
    assert not np.array_equal(seq["a"], seq["b"])
    tw.close()


def test_without_a_compiler_the_twin_runs_on_the_python_kernel_and_says_so_once(tmp_path):
    """In a fresh process (no native library loaded yet, none in its empty cache), a compiler that does not
    exist: two twins asking for the native kernel run on the Python kernel, and one line says why."""
    code = ("from pamtwin import Twin\n"
            "from pamtwin.params import PROFILES\n"
            "twins = [Twin(PROFILES['ideal'], overrides={'sim.kernel': 'native'}) for _ in range(2)]\n"
            "twins[0].step([6.0, 4.0])\n"
            "print(' '.join(tw.kernel for tw in twins))\n")
    env = dict(os.environ, CC=str(tmp_path / "no-such-cc"), PAMTWIN_CACHE=str(tmp_path / "cache"))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["python", "python"]
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and "native PAM kernel is unavailable" in err[0] and "no C compiler" in err[0], err


def test_the_library_is_built_once_per_source_and_renamed_into_place(tmp_path):
    first = native.build(folder=tmp_path)
    assert first.is_file() and first.name.startswith("pam_kernel-") and first.suffix == ".so"
    mtime = first.stat().st_mtime_ns
    assert native.build(folder=tmp_path) == first and first.stat().st_mtime_ns == mtime   # cached
    assert [p.name for p in tmp_path.iterdir()] == [first.name]                         # no temporary left
    edited = tmp_path / "edited.c"
    edited.write_text(native.SOURCE.read_text() + "\n/* edited */\n")
    assert native.build(edited, folder=tmp_path) != first                                # a new source, a new key


@pytest.mark.parametrize("profile", ["ideal", "bench"])
def test_held_commands_snapshots_and_checks_agree(profile):
    """A held command (step()), set_state after get_state, and the divergence check, on both kernels."""
    from pamtwin.errors import SimulationDiverged
    py, nat = _pair(profile)
    out = {}
    for tw in (py, nat):
        tw.reset(angle_rad=-0.1, pressures_pa=[4e5, 2e5])
        for k in range(50):
            tw.step([7.0, 3.0 + 0.01 * k])
        for _ in range(50):
            tw.step()                                  # holds the last command
        snap = tw.get_state()
        rows = []
        for k in range(100):
            tw.step(np.array([5.0 + math.sin(k / 9), 5.0]))
            rows.append((tw.angle_rad, *tw.pressures_pa()))
        tw.set_state(snap)
        again = []
        for k in range(100):
            tw.step(np.array([5.0 + math.sin(k / 9), 5.0]))
            again.append((tw.angle_rad, *tw.pressures_pa()))
        assert again == rows
        out[tw.kernel] = rows
        tw.data.act[tw.physics.actadr[0]] = 1e12       # an unphysical content: the next period must stop
        with pytest.raises(SimulationDiverged, match="pressure of muscle_1"):
            tw.step([5.0, 5.0])
    assert out["python"] == out["native"]


def test_the_period_steps_with_the_library_the_hooks_are_installed_in():
    """pam_period calls the mj_step of the libmujoco the bindings loaded (not a second copy of it,
    whose hooks would be empty): the hook installed through the bindings is that library's."""
    import ctypes
    import pathlib
    tw = Twin(PROFILES["ideal"], overrides={"sim.kernel": "native"})
    assert tw._period is not None
    lib = next(iter(sorted(pathlib.Path(mujoco.__file__).parent.glob("libmujoco.so*"))
                    + sorted(pathlib.Path(mujoco.__file__).parent.glob("libmujoco*.dylib"))))
    hook = ctypes.c_void_p.in_dll(ctypes.CDLL(str(lib)), "mjcb_control").value
    assert hook == ctypes.cast(native.library().pam_control, ctypes.c_void_p).value
    tw.close()


def test_what_the_c_parameters_cannot_hold_is_refused_in_one_line():
    from pamtwin.errors import ParameterError
    volts = np.linspace(0.0, 10.0, native.MAXCURVE + 1).tolist()
    curve = [(v - 5.0) / 5.0 for v in volts]
    over = {"valve.opening_curve_v": volts, "valve.opening_curve": curve}
    assert Twin(BENCH, overrides={**over, "sim.kernel": "python"}).kernel == "python"   # the Python kernel takes it
    with pytest.raises(ParameterError, match=r"^sim.kernel = native: valve.opening_curve: 65 points") as err:
        Twin(BENCH, overrides={**over, "sim.kernel": "native"})
    assert len(str(err.value).splitlines()) == 1
