"""pamtwin.batch: a batch member gives the single run of its scenario and parameters, bit for bit."""
import numpy as np
import pytest

from pamtwin.errors import ParameterError
from pamtwin.run.loop import ArrayCollector, run_scenario
from pamtwin.run.scenario import load_scenario
from pamtwin.twin import native

pytestmark = pytest.mark.skipif(not native.available(), reason="the batch runs the native kernel")

KEYS = ["t_s", "angle_rad", "velocity_rad_s", "angle_ref_rad", "p1_pa", "p2_pa", "p1_ref_pa", "u1_v", "u2_v",
        "f1_n", "f2_n", "s1_m", "s2_m", "payload_kg"]


def _single(sc):
    c = ArrayCollector(KEYS)
    res = run_scenario(sc, None, on_sample=c.write, progress=False)
    return res, c.arrays()


def _batch(scs, nthread, shared=True):
    from pamtwin.batch import Batch
    cols = {}

    def sinks(m):
        cols[m.index] = ArrayCollector(KEYS)
        return [cols[m.index]]
    with Batch(scs, nthread=nthread, sinks=sinks) as b:
        before = b.model_bytes()
        res = b.run()
        after = b.model_bytes()
        if shared:      # members of equal parameters and payload share a model
            assert len(b._copies) < len(scs)
    return res, [cols[i].arrays() for i in range(len(scs))], before, after


def _scenarios():
    d = 0.3
    return [
        load_scenario("square-4bar", ["payload.mass_kg=1.5", "initial.angle_deg=0"], duration_s=d),
        load_scenario("square-4bar", ["payload.mass_kg=4.0", "initial.angle_deg=6"], duration_s=d),
        load_scenario("square-4bar", ["payload.mass_kg=0.5", "initial.angle_deg=-5",
                                      "initial.pressures_bar_gauge=[3.5, 4.5]"], duration_s=d),
        # friction and a mismatched controller (its nominal model), per member
        load_scenario("square-4bar", ["params.arm.stiction_nm=0.03", "params.arm.bristle_damping_nm_s_rad=1.0",
                                      "controller.nominal_payload_kg=2.5"], duration_s=d),
        # sensor noise: each member its own stream
        load_scenario("square-4bar", ["controller.noise.pressure_std_bar=0.02", "controller.noise.seed=3",
                                      "controller.noise.angle_std_deg=0.05"], duration_s=d),
        load_scenario("square-4bar", ["controller.noise.pressure_std_bar=0.02", "controller.noise.seed=4",
                                      "controller.noise.angle_std_deg=0.05"], duration_s=d),
        # a payload change during the run, and a shorter run that ends first
        load_scenario("square-4bar", ["payload.mass_kg=1.0", "payload.changes=[{t_s: 0.1, mass_kg: 3.0}]"],
                      duration_s=d),
        load_scenario("pid-square-4bar", [], duration_s=0.2),
        load_scenario("open-loop-chirp", ["payload.mass_kg=1.5"], duration_s=d),
        load_scenario("square-4bar", ["payload.mass_kg=1.5", "initial.angle_deg=0"], duration_s=d),
    ]


def test_members_equal_single_runs_at_one_and_two_threads():
    """Varied payloads, initial states, friction, controllers, noise seeds and a payload schedule: every
    member's samples are the single run's, bit for bit, at 1 and at 2 threads; the models are not written."""
    scs = _scenarios()
    singles = [_single(sc) for sc in scs]
    runs = {n: _batch(scs, n) for n in (1, 2)}
    for n, (res, arrays, before, after) in runs.items():
        assert before == after, "stepping wrote a model"
        for i, ((sres, s), r, a) in enumerate(zip(singles, res, arrays)):
            assert r.status == "complete" and r.samples == sres.samples, (n, i)
            for k in KEYS:
                assert np.array_equal(a[k], s[k], equal_nan=True), (n, i, k)
            assert r.summary["final_angle_deg"] == sres.summary["final_angle_deg"]
            assert r.summary.get("max_abs_error_deg") == sres.summary.get("max_abs_error_deg")
    assert not np.array_equal(runs[1][1][4]["p1_pa"], runs[1][1][5]["p1_pa"])   # the seeds differ


def test_tube_lengths_per_member():
    """Tube lengths > 0 (the two-node line's constants are per member in C) in one batch, against single runs."""
    scs = [load_scenario("tube-10m", [f"params.line.tube_length_m={x}", f"payload.mass_kg={m}"], duration_s=0.2)
           for x, m in ((10.0, 1.5), (4.0, 1.5), (20.0, 3.0))]
    singles = [_single(sc) for sc in scs]
    res, arrays, before, after = _batch(scs, 2, shared=False)
    assert before == after
    for (sres, s), r, a in zip(singles, res, arrays):
        assert r.status == "complete"
        for k in KEYS:
            assert np.array_equal(a[k], s[k], equal_nan=True), k


def test_structure_must_be_shared():
    """A tube of 0 and one of 10 m give the two-node line different state layouts: not one batch."""
    from pamtwin.batch import Batch, structure_key
    a = load_scenario("square-4bar", duration_s=0.05)
    b = load_scenario("tube-10m", duration_s=0.05)
    from pamtwin.run.loop import scenario_params
    assert structure_key(scenario_params(a)) != structure_key(scenario_params(b))
    with pytest.raises(ParameterError, match="structure"):
        Batch([a, b])


def test_the_python_kernel_does_not_batch():
    """The batch's physics callbacks must be C: a member on the Python kernel is refused in one line."""
    from pamtwin.batch import Batch
    sc = load_scenario("square-4bar", ["params.sim.kernel=python"], duration_s=0.05)
    with pytest.raises(ParameterError, match="native kernel"):
        Batch([sc])


def test_member_log(tmp_path):
    """A member's MCAP log (the run's LogSink) holds the single run's samples."""
    from pamtwin.batch import log_sinks, run_batch
    from pamtwin.log.reader import read_log
    sc = load_scenario("square-4bar", ["payload.mass_kg=2.0"], duration_s=0.1)
    res = run_batch([sc, sc], sinks=log_sinks([tmp_path / "a.mcap", tmp_path / "b.mcap"]))
    single = run_scenario(sc, tmp_path / "s.mcap", progress=False)
    assert [r.status for r in res] == ["complete", "complete"]
    ref = read_log(single.path)
    for name in ("a.mcap", "b.mcap"):
        got = read_log(tmp_path / name)
        assert got.status == "complete" and set(got.signals) == set(ref.signals)
        for k, v in ref.signals.items():
            assert np.array_equal(got.signals[k], v, equal_nan=True), k


def test_bench_keys():
    """``pamtwin bench --json``'s batch figures, on a small batch."""
    from pamtwin.batch.bench import measure_batch, report_batch
    r = measure_batch(4, 0.05)
    assert r["statuses_complete"] == 4 and r["nthread"] >= 1
    assert r["efficiency"] > 0 and r["aggregate_real_time_factor"] > 0
    assert abs(r["share_controller"] + r["share_batch_step"] + r["share_python_loop"] - 1.0) < 1e-9
    assert "efficiency" in report_batch(r)


def test_sweep_points_in_batches_equal_points_one_by_one(tmp_path):
    """``pamtwin sweep --batch``'s worker task: every row as the point's single run gives it (but the wall
    times and the pid), with payloads, a mismatch, tubes (another structure), a diverging and a failing point."""
    import yaml

    from pamtwin.campaigns import load_sweep, make_plan
    from pamtwin.campaigns.worker import run_point, run_points
    from pamtwin.params import PROFILES
    doc = {"base": "square-4bar", "duration_s": 0.3,
           "grid": [{"study": "payload", "controller.type": ["cascade", "pid-cascade"], "payload.mass_kg": [0, 3]},
                    {"study": "mismatch", "mismatch.valve_pct": [-30, 30]},
                    {"study": "tube", "params.line.tube_length_m": [5.0, 10.0]},
                    {"study": "bad", "initial.pressures_bar_gauge": [[3.0, 3.0, 3.0]]}]}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(doc))
    tasks = [e.task for e in make_plan(load_sweep(tmp_path / "s.yaml"))]
    div = {"base": "open-loop-steps", "duration_s": 1.0, "sets": [f"params_file={PROFILES['ideal']}"],
           "grid": {"params.valve.sonic_conductance_m3_s_pa": [2.75e-8, "1e-4"]}}
    (tmp_path / "d.yaml").write_text(yaml.safe_dump(div))
    tasks += [e.task for e in make_plan(load_sweep(tmp_path / "d.yaml"))]
    one = [run_point(t) for t in tasks]
    many = run_points(tasks)
    assert [r.status for r in one] == [r.status for r in many], [(r.run_id, r.status, r.error) for r in many]
    assert {"complete", "diverged", "failed"} <= {r.status for r in one}, [(r.status, r.error) for r in one]
    for a, b in zip(one, many):
        ca, cb = a.cells(), b.cells()
        for k in ("sim_wall_s", "wall_s", "real_time_factor", "worker_pid"):
            ca.pop(k), cb.pop(k)
        if a.status == "diverged":
            # the same period and the same check; the pressure it quotes is at the muscle's current length in the
            # batch, at the start of the last substep in the twin (Twin._check reads before Twin._sync)
            ea, eb = ca.pop("error"), cb.pop("error")
            assert ea.split(" = ")[:2] == eb.split(" = ")[:2] and ea.split(" Pa ")[1] == eb.split(" Pa ")[1]
        same = {k: ca[k] == cb[k] or (isinstance(ca[k], float) and isinstance(cb[k], float)
                                      and np.isnan(ca[k]) and np.isnan(cb[k])) for k in ca}
        assert ca.keys() == cb.keys() and all(same.values()), (a.run_id, [k for k, v in same.items() if not v])


def _no_sinks(scs, nthread):
    from pamtwin.batch import Batch
    with Batch(scs, nthread=nthread) as b:
        res = b.run()
        return res, b.batch.state.copy(), list(b.in_c)


def test_members_in_c_equal_the_python_loop_and_single_runs():
    """Without sinks the closed-loop members with the compiled cascade run their readout, noise, cascade and
    command in C (pamtwin.batch.cascade): the batch's whole final state is the Python loop's (the members with
    sinks), bit for bit, and the summaries the single runs'; alone (no position stage after the step) and
    mixed with members in Python (the PID cascade, an open loop)."""
    from pamtwin.batch import Batch
    scs = _scenarios()
    singles = [_single(sc)[0] for sc in scs]
    with Batch(scs, nthread=2, sinks=lambda m: [ArrayCollector(KEYS)]) as b:
        b.run()
        python_state = b.batch.state.copy()
        assert b.in_c == []
    closed = [i for i, sc in enumerate(scs) if sc.name in ("square-4bar",)]
    for n in (1, 2):
        res, state, in_c = _no_sinks(scs, n)
        assert in_c == closed, in_c
        assert np.array_equal(state, python_state), n
        for r, s in zip(res, singles):
            assert r.status == "complete" and r.samples == s.samples
            for key in ("final_angle_deg", "final_pressures_bar_gauge", "max_abs_error_deg"):
                assert r.summary.get(key) == s.summary.get(key), key
    only = [scs[i] for i in closed]
    res, state, in_c = _no_sinks(only, 2)
    assert in_c == list(range(len(only)))
    assert np.array_equal(state, python_state[closed])
    for r, i in zip(res, closed):
        for key in ("final_angle_deg", "final_pressures_bar_gauge", "max_abs_error_deg"):
            assert r.summary.get(key) == singles[i].summary.get(key), key
        assert r.summary["controller_us_per_step"] > 0


@pytest.mark.parametrize("sets, muscle", [
    ([], False),                                                    # bench: sensor lag, elastic attachment
    (["params_file=ideal"], True),                                  # the muscle's pressure from its length
    (["params.sensors.pressure_time_constant_s=0", "params.tendon.stiffness_n_m=0",
      "params.muscles.muscle_1.pressure_offset_pa=1200", "params.muscles.muscle_2.pressure_offset_pa=-800"], False),
    (["params.line.tube_length_m=6", "params.line.pressure_sensor=valve", "params.sensors.pressure_time_constant_s=0"],
     False),
    (["params.line.tube_length_m=6", "params_file=ideal"], True),
])
def test_readout_in_c_is_the_twins(sets, muscle):
    """The C readout of every member (joint angle and velocity, the pressure sensors with their lag, offset and
    place) is the twin's Python readout on the member's rows, bit for bit, after some closed-loop periods."""
    from pamtwin.batch import Batch
    from pamtwin.batch.cascade import MemberCascades
    from pamtwin.params import PROFILES
    sets = [f"params_file={PROFILES['ideal']}" if s == "params_file=ideal" else s for s in sets]
    scs = [load_scenario("square-4bar", sets + [f"payload.mass_kg={x}", f"initial.angle_deg={a}"], duration_s=d)
           for x, a, d in ((0.5, -4, 0.05), (3.0, 5, 0.08))]
    with Batch(scs, nthread=1) as b:
        b.run()
        reader = MemberCascades(b.batch, b.members, control=False)
        angle, velocity, sensed = reader.read()
        for i, m in enumerate(b.members):
            assert angle[i] == m.angle_rad and velocity[i] == m.velocity_rad_s
            assert sensed[i].tolist() == m.sensor_pressures_pa(m.driver.sensor_at_valve)
            assert (sensed[i].tolist() == m.pressures_pa()) == muscle     # the sensors read the muscles or not


@pytest.mark.parametrize("lag", ["0", "0.0014"])
def test_a_member_in_c_diverges_as_its_single_run(lag):
    """A diverging closed-loop member in C stops in its single run's period with its check, the others go on;
    with the position stage after every step (the sensors at the muscles) and without it (a sensor lag)."""
    from pamtwin.batch import Batch
    from pamtwin.errors import SimulationDiverged
    from pamtwin.params import PROFILES
    sets = [f"params_file={PROFILES['ideal']}", f"params.sensors.pressure_time_constant_s={lag}"]
    bad = load_scenario("square-4bar", sets + ["params.valve.sonic_conductance_m3_s_pa=1e-4"], duration_s=0.1)
    good = load_scenario("square-4bar", sets, duration_s=0.05)
    with pytest.raises(SimulationDiverged) as single:
        run_scenario(bad, None, progress=False)
    with Batch([good, bad, good]) as b:
        res = b.run()
        assert b.in_c == [0, 1, 2]
    assert [r.status for r in res] == ["complete", "diverged", "complete"]
    assert res[1].samples == round(single.value.t_s / 1e-3) and res[0].samples == 50
    # the same check and period; the pressure quoted is at the muscle's current length in the batch
    assert res[1].reason.split(" = ")[:2] == str(single.value).split(" = ")[:2]
    assert res[2].summary == res[0].summary


@pytest.mark.parametrize("profile", ["bench", "ideal"])
def test_angle_trace_in_c_is_the_samples(profile):
    """A sweep point's AngleTrace filled by a member in C (times, references, angles, the last sample's angle
    and pressures) is the one its samples give in Python (a second sink keeps the member there)."""
    from pamtwin.batch import Batch
    from pamtwin.batch.cascade import AngleTrace
    from pamtwin.params import PROFILES
    from pamtwin.run.loop import CallbackSink
    scs = [load_scenario("square-4bar", [f"params_file={PROFILES[profile]}", f"payload.mass_kg={x}",
                                         "controller.noise.pressure_std_bar=0.01"], duration_s=d)
           for x, d in ((0.5, 0.12), (3.0, 0.08))]
    got = {}
    for where in ("c", "python"):
        traces = [AngleTrace() for _ in scs]
        extra = [] if where == "c" else [CallbackSink(lambda s: None)]
        with Batch(scs, sinks=lambda m: [traces[m.index]] + extra) as b:
            b.run()
            assert b.in_c == ([0, 1] if where == "c" else [])
        got[where] = [(tr.t, tr.ref, tr.angle, {k: tr.last[k] for k in ("angle_rad", "p1_pa", "p2_pa")})
                      for tr in traces]
    assert got["c"] == got["python"]
    assert [len(g[0]) for g in got["c"]] == [120, 80]
