"""The one run loop: runs, renders and replays step the twin through it; faults leave a readable log."""
import math
import pathlib
import signal
import sys

import numpy as np
import pytest

import pamtwin.render.jobs as jobs
import pamtwin.run.loop as loop
from pamtwin.analysis.replay import replay
from pamtwin.campaigns.plan import PointTask
from pamtwin.campaigns.worker import run_point
from pamtwin.log import STATUS_NAME, read_log
from pamtwin.params import load_params
from pamtwin.render import RenderJob
from pamtwin.run.drivers import Command, OpenLoopDriver
from pamtwin.run.loop import LogSink, run_loop, run_scenario, sample_builder
from pamtwin.run.scenario import load_scenario, resolved
from pamtwin.twin.core import Twin

PAMTWIN = pathlib.Path(loop.__file__).resolve().parents[1]


@pytest.fixture
def steps_from(monkeypatch):
    """Counts ``Twin.step`` calls by the function that made them."""
    callers: dict[str, int] = {}
    real = Twin.step

    def step(self, *args, **kw):
        code = sys._getframe(1).f_code
        key = f"{pathlib.Path(code.co_filename).name}:{code.co_name}"
        callers[key] = callers.get(key, 0) + 1
        return real(self, *args, **kw)
    monkeypatch.setattr(Twin, "step", step)
    return callers


# the body of the one loop: run_loop runs it to its end, an environment pauses it between two steps
LOOP = f"{pathlib.Path(loop.__file__).name}:{loop.loop_steps.__name__}"


def test_a_run_and_a_sweep_point_step_the_twin_only_in_the_loop(steps_from):
    res = run_scenario(load_scenario("square-4bar", duration_s=0.05), None, progress=False)
    assert steps_from == {LOOP: res.samples} and res.samples == 50
    sc = load_scenario("open-loop-steps", duration_s=0.03)
    p = load_params()
    task = PointTask(run_id="0", raw=sc.raw | {"duration_s": 0.03}, base_dir=sc.base_dir, metrics={},
                     atmospheric_pa=p.gas.atmospheric_pa, angle_limit_rad=p.arm.angle_limit_rad,
                     controller_type="", scenario=sc.name, kind=sc.kind, duration_s=0.03)
    row = run_point(task)
    assert row.status == "complete" and steps_from == {LOOP: 80}


def test_replays_step_the_twin_only_in_the_loop(steps_from, tmp_path):
    rec = tmp_path / "c.mcap"
    run_scenario(load_scenario("square-no-load", duration_s=0.1), rec, progress=False)
    steps_from.clear()
    for mode in ("open", "pressure", "closed"):
        assert replay(rec, mode)["samples"] == 100
    assert steps_from == {LOOP: 300}


class _NoGLView:
    """Stands in for ArmView: the frames are blank, the loop is the real one."""

    def __init__(self, model, width, height, *args, **kw):
        self.buf = np.zeros((height, width, 3), dtype=np.uint8)
        self.drawn_at = []

    def draw(self, data, pressures_pa, ref_angle_rad=None, ghosts=(), lines=()):
        self.drawn_at.append(float(data.qpos[0]))
        return self.buf

    def close(self):
        pass


def test_a_scenario_render_steps_the_twin_only_in_the_loop(steps_from, monkeypatch, tmp_path):
    views = []
    monkeypatch.setattr(jobs, "ArmView", lambda *a, **kw: views.append(_NoGLView(*a, **kw)) or views[-1])
    job = RenderJob(out=str(tmp_path / "x.png"), source="open-loop-steps", frame=0.0505, width=64, height=48,
                    log_out=str(tmp_path / "x.mcap"), duration=0.1, progress=False)
    res = jobs.run_job(job, gl="none")
    assert res.frames == 1 and (tmp_path / "x.png").is_file()
    assert steps_from == {LOOP: 100}     # --log: the whole duration
    log = read_log(tmp_path / "x.mcap")
    # the still shows the state at the first control instant at or after 0.0505 s: t = 0.051 s, sample 51
    assert res.first_t_s == pytest.approx(0.051) and views[0].drawn_at == [log.signals["angle_rad"][51]]


def test_no_other_module_steps_a_twin():
    """Outside the loop only the twin itself (its doctest) and the benchmark of bare Twin.step call it."""
    allowed = {PAMTWIN / "run" / "loop.py", PAMTWIN / "twin" / "core.py", PAMTWIN / "cli" / "bench.py"}
    found = [str(p.relative_to(PAMTWIN)) for p in PAMTWIN.rglob("*.py")
             if p not in allowed and ("tw.step(" in p.read_text() or "twin.step(" in p.read_text())]
    assert found == []


class _Fault(RuntimeError):
    pass


class _FailingDriver(OpenLoopDriver):
    def __init__(self, sc, twin, at_step):
        super().__init__(sc, twin)
        self.at_step = at_step

    def __call__(self, t, twin):
        if round(t / twin.control_dt_s) == self.at_step:
            raise _Fault("valve card lost")
        return super().__call__(t, twin)


def _finalized(path, n_samples, reason):
    log = read_log(path)
    assert not log.recovered and len(log) == n_samples
    assert log.status == "failed" and reason in log.metadata[STATUS_NAME]["reason"]
    np.testing.assert_array_equal(log.signals["t_s"], np.arange(n_samples) * 1e-3)
    return log


def test_a_driver_fault_mid_run_leaves_a_finalized_log_up_to_the_fault(tmp_path):
    sc = load_scenario("open-loop-steps", duration_s=1.0)
    p = load_params()
    out = tmp_path / "d.mcap"
    with Twin(p) as tw:
        loop.prepare(sc, tw, p)   # the initial state
        with pytest.raises(_Fault):
            run_loop(tw, _FailingDriver(sc, tw, 700), 1000, [LogSink(out, resolved(sc), p.to_dict())])
    log = _finalized(out, 700, "_Fault: valve card lost")   # samples 0..699: step 700 never decided
    assert log.metadata[STATUS_NAME]["t_end_s"] == repr(700 * 1e-3)
    # what was logged is what the run without the fault logs
    ref = []
    run_scenario(sc, None, progress=False, on_sample=ref.append)
    np.testing.assert_array_equal(log.signals["angle_rad"], [s["angle_rad"] for s in ref[:700]])


def test_a_sink_fault_mid_run_leaves_a_finalized_log_up_to_the_fault(tmp_path):
    def on_sample(smp):
        if smp["t_s"] > 0.3995:
            raise _Fault("disk full")
    out = tmp_path / "s.mcap"
    with pytest.raises(_Fault):
        run_scenario(load_scenario("square-4bar", duration_s=1.0), out, progress=False, on_sample=on_sample)
    _finalized(out, 401, "_Fault: disk full")   # the log sink comes first: sample 400 is in


def test_every_sink_is_closed_when_one_fails_to_close(tmp_path):
    closed = []

    class Bad:
        def write(self, smp):
            pass

        def close(self, status, reason, t_end_s):
            closed.append(("bad", status))
            raise _Fault("cannot close")

    class Good(Bad):
        def close(self, status, reason, t_end_s):
            closed.append(("good", status, t_end_s))
    sc = load_scenario("open-loop-steps", duration_s=0.01)
    p = load_params()
    with Twin(p) as tw, pytest.raises(_Fault, match="cannot close"):
        run_loop(tw, loop.prepare(sc, tw, p), 10, [Bad(), Good()])
    assert closed == [("bad", "complete"), ("good", "complete", pytest.approx(0.01))]


def _cmd(**kw):
    return Command(**{"u_v": [6.0, 4.0], **kw})


def test_sample_maps_muscle_k_to_field_k_plus_1_and_fills_references():
    two = sample_builder(2)(0.5, 0.1, 0.2, [3e5, 4e5], [0.20, 0.21], [100.0, 200.0], 1.5, _cmd())
    assert two == {"t_s": 0.5, "angle_rad": 0.1, "velocity_rad_s": 0.2, "angle_ref_rad": 0.1,
                   "p1_pa": 3e5, "p2_pa": 4e5, "p1_ref_pa": 3e5, "p2_ref_pa": 4e5, "u1_v": 6.0, "u2_v": 4.0,
                   "f1_n": 100.0, "f2_n": 200.0, "payload_kg": 1.5, "s1_m": 0.20, "s2_m": 0.21}
    ref = sample_builder(2)(0.5, 0.1, 0.2, [3e5, 4e5], [0.2, 0.2], [1.0, 2.0], 0.0,
                            _cmd(angle_ref_rad=0.3, p_ref_pa=[5e5, 2e5], tau_ref_nm=1.25))
    assert (ref["angle_ref_rad"], ref["p1_ref_pa"], ref["p2_ref_pa"], ref["tau_ref_nm"]) == (0.3, 5e5, 2e5, 1.25)
    # one muscle: its values fill the second muscle's fields (the contract has both)
    one = sample_builder(1)(0.0, 0.0, 0.0, [3e5], [0.2], [50.0], 0.0, Command([7.0]))
    assert (one["p2_pa"], one["p2_ref_pa"], one["u2_v"], one["f2_n"], one["s2_m"]) == (3e5, 3e5, 7.0, 50.0, 0.2)
    # three: a third field each; prescribed pressures leave the valves NaN
    three = sample_builder(3)(0.0, 0.0, 0.0, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0], 0.0,
                              Command(None, [1.5, 2.5, 3.5], None, [1.5, 2.5, 3.5], None, 2.0))
    assert (three["p3_pa"], three["p3_ref_pa"], three["f3_n"], three["s3_m"]) == (3.0, 3.5, 9.0, 6.0)
    assert all(math.isnan(three[f"u{i}_v"]) for i in (1, 2, 3)) and three["tau_ext_nm"] == 2.0


def test_a_command_of_pressures_and_external_torque_is_applied(tmp_path):
    class Hold:
        def reset(self, twin):
            pass

        def __call__(self, t, twin):
            return Command(None, [4e5, 2e5], None, None, None, 3.0)
    rows = loop.ArrayCollector(["p1_pa", "p2_pa", "tau_ext_nm", "u1_v"])
    with Twin() as tw:
        tw.reset(pressures_pa=[3e5, 3e5])
        assert run_loop(tw, Hold(), 300, [rows]) == 300
        assert tw.data.qfrc_applied[0] == 3.0
    a = rows.arrays()
    assert a["p1_pa"][-1] == pytest.approx(4e5, rel=1e-3) and a["p2_pa"][-1] == pytest.approx(2e5, rel=1e-3)
    assert np.all(a["tau_ext_nm"] == 3.0) and np.all(np.isnan(a["u1_v"]))


class _SignalsItself(OpenLoopDriver):
    """Sends itself ``times`` SIGTERMs while deciding step 300."""

    def __init__(self, sc, twin, times):
        super().__init__(sc, twin)
        self.times = times

    def __call__(self, t, twin):
        if round(t / twin.control_dt_s) == 300:
            for _ in range(self.times):
                signal.raise_signal(signal.SIGTERM)
        return super().__call__(t, twin)


@pytest.mark.parametrize("times,stuck_after_s,samples", [(1, None, 301), (2, 0.0, 300), (2, None, 301)])
def test_an_interrupt_stops_between_steps_and_a_second_one_at_once(tmp_path, monkeypatch, times, stuck_after_s,
                                                                    samples):
    """The first SIGTERM ends the run before the next step (step 300's sample is whole); a second one raises
    now once the loop counts as stuck (STUCK_AFTER_S after the first: here 0), and waits sooner (the default)."""
    if stuck_after_s is not None:
        monkeypatch.setattr(loop, "STUCK_AFTER_S", stuck_after_s)
    before = signal.getsignal(signal.SIGTERM)
    sc = load_scenario("open-loop-steps", duration_s=1.0)
    p = load_params()
    out = tmp_path / "i.mcap"
    with Twin(p) as tw:
        loop.prepare(sc, tw, p)
        with pytest.raises(loop.Interrupted, match=f"signal {int(signal.SIGTERM)}"):
            run_loop(tw, _SignalsItself(sc, tw, times), 1000, [LogSink(out, resolved(sc), p.to_dict())])
    log = read_log(out)
    assert not log.recovered and len(log) == samples and log.status == "interrupted"
    assert signal.getsignal(signal.SIGTERM) is before   # the handler is put back
