"""`controller.runtime`: the exported C cascade stepped in the closed loop, against the Python cascade.

Whole closed-loop runs of the twin with each runtime give the same valve
commands, pressure references and torque references bit for bit where the
C's preview sum goes through numpy's own dot product (``NativeCascade.exact``:
the BLAS numpy loaded is found), else to rounding (then bit for bit without
preview only); and the C step fed the Python run's own measurements gives
the Python cascade's outputs sample by sample.  ``native`` is the default
where the step is exact.
"""
from __future__ import annotations

import dataclasses
import shutil

import numpy as np
import pytest

from pamtwin.errors import ScenarioError
from pamtwin.run import native_cascade as nc
from pamtwin.run.loop import ArrayCollector, prepare, run_loop, scenario_params, steps_of
from pamtwin.run.scenario import load_scenario
from pamtwin.twin.core import Twin

KEYS = ("u1_v", "u2_v", "p1_ref_pa", "p2_ref_pa", "tau_ref_nm", "angle_rad", "p1_pa", "p2_pa")
COMMANDS = ("u1_v", "u2_v", "p1_ref_pa", "p2_ref_pa", "tau_ref_nm")
OUT_FIELDS = ("u1_v", "u2_v", "p1_ref_pa", "p2_ref_pa", "tau_ref_nm", "v", "v1_pa_s", "v2_pa_s", "angle_rate_rad_s")
#: Whole runs with preview: the largest difference of each logged command, against its largest magnitude
#: (measured about 1e-10 in degrees; the twin carries each rounding difference into the next period).
RUN_RTOL = 1e-8


def _compiler() -> bool:
    import os
    return any(shutil.which(c) for c in (os.environ.get("CC") or "cc", "cc", "gcc", "clang") if c)


pytestmark = pytest.mark.skipif(not _compiler(), reason="no C compiler ($CC, cc, gcc or clang) on this machine: "
                                                        "the native cascade cannot be built here")


def record(sets=(), duration_s=None):
    """A closed-loop run of ``square-4bar`` with ``--set`` strings ``sets``: (the logged commands, the driver)."""
    sc = load_scenario("square-4bar", list(sets), duration_s=duration_s)
    p = scenario_params(sc)
    twin = Twin(p)
    try:
        driver = prepare(sc, twin, p)
        col = ArrayCollector(KEYS)
        run_loop(twin, driver, steps_of(sc.duration_s, p.sim.control_dt_s), [col])
    finally:
        twin.close()
    return col.arrays(), driver


def pair(sets=(), duration_s=None):
    """The run with the Python cascade and with the native one; and whether the native one is exact."""
    py, dpy = record([*sets, "controller.runtime=python"], duration_s)
    nat, dnat = record([*sets, "controller.runtime=native"], duration_s)
    assert dpy.native is None and dnat.native is not None, nc.why()
    return py, nat, dnat.native.exact


def assert_same_run(py, nat, exact):
    for k in KEYS if exact else COMMANDS:
        if exact:
            np.testing.assert_array_equal(nat[k], py[k], err_msg=k)
        else:
            assert np.max(np.abs(nat[k] - py[k])) <= RUN_RTOL * np.max(np.abs(py[k])), k


def test_native_is_the_default_where_it_is_exact():
    _, driver = record(duration_s=0.01)
    assert driver.cs.runtime == "native"
    assert (driver.native is not None) == (nc.host_dot() is not None)


def test_numpy_s_dot_is_found_here():
    """The wheels of numpy on Linux and macOS ship scipy-openblas: its ddot must be found (or say which BLAS)."""
    import numpy
    blas = numpy.show_config(mode="dicts")["Build Dependencies"]["blas"].get("name", "")
    if "openblas" not in blas:
        pytest.skip(f"numpy is built with {blas!r}, not scipy-openblas: the native cascade is exact only to rounding")
    assert nc.host_dot() is not None


def test_whole_default_run_matches_the_python_cascade():
    """square-4bar as shipped (GPC in rad, N = 300 with preview), all 8.4 s."""
    py, nat, exact = pair()
    assert len(py["u1_v"]) == 8400
    assert_same_run(py, nat, exact)
    assert np.any(py["u1_v"] > 0) and np.any(py["u1_v"] < 10)      # the loop acts: not saturated throughout


@pytest.mark.parametrize("sets", [
    pytest.param(["controller.preview=false"], id="rad-no-preview"),
    pytest.param(["controller.preview=false", "controller.gpc_error_units=deg", "controller.gpc_horizon=60"],
                 id="deg-no-preview"),
])
def test_without_preview_the_runs_are_bit_for_bit(sets):
    py, nat, _ = pair(sets, duration_s=3.0)
    for k in KEYS:
        np.testing.assert_array_equal(nat[k], py[k], err_msg=k)


@pytest.mark.parametrize("sets", [
    pytest.param(["controller.gpc_error_units=deg"], id="deg-preview"),
    pytest.param(["controller.pressure_feedforward=true", "controller.v_limit_rad_s2=40",
                  "controller.nominal_tube=true"], id="feedforward-clip-tube"),
])
def test_other_settings_match_the_python_cascade(sets):
    py, nat, exact = pair(sets, duration_s=3.0)
    assert_same_run(py, nat, exact)


def test_without_numpy_s_dot_the_default_is_python_and_native_agrees_to_rounding(monkeypatch):
    monkeypatch.setattr(nc, "_libs", {})
    monkeypatch.setattr(nc, "_host_dot", [None])
    sets = ["controller.gpc_error_units=deg"]
    _, default = record(sets, duration_s=0.01)
    assert default.native is None
    py, nat, exact = pair(sets, duration_s=3.0)
    assert not exact
    assert_same_run(py, nat, False)
    # whether the C's own order of the preview sum shows in the commands depends on the BLAS numpy loaded
    # (with some builds the two orders give the same bits over this whole run): only agreement to
    # rounding is promised here, and that is what assert_same_run checks


class Recording:
    """A scenario's driver, with what it measured at each period written down."""

    def __init__(self, inner):
        self.inner, self.rows = inner, []

    def reset(self, twin):
        self.reset_measure = self.inner.measure(twin)
        self.inner.reset(twin)

    def __call__(self, t, twin):
        self.rows.append((t, *self.inner.measure(twin)))
        return self.inner(t, twin)


@pytest.fixture(scope="module")
def measured():
    sc = load_scenario("square-4bar", ["controller.runtime=python"], duration_s=2.0)
    p = scenario_params(sc)
    twin = Twin(p)
    try:
        rec = Recording(prepare(sc, twin, p))
        run_loop(twin, rec, steps_of(sc.duration_s, p.sim.control_dt_s))
    finally:
        twin.close()
    return rec


def lockstep(ctrl, rec, horizon):
    """The Python ``ctrl`` and its C step over the same measurements: two arrays of :data:`OUT_FIELDS`."""
    ref = rec.inner.ref_rad
    native = nc.native_cascade(ctrl, ref, horizon)
    assert native is not None, nc.why()
    assert native.exact == (nc.host_dot() is not None and np.shape(ctrl.torque_loop.loop1.A) == (1, 1))
    ctrl.reset(*rec.reset_measure)
    native.reset(*rec.reset_measure)
    py, c = [], []
    for k, (t, angle, p1, p2) in enumerate(rec.rows):
        o = ctrl.step(t, ref[k], angle, p1, p2, ref[k + 1:k + 1 + horizon] if horizon else None)
        n = native.step(k, t, angle, p1, p2)
        assert n.allocation_mode == o.allocation_mode, k
        py.append([getattr(o, f) for f in OUT_FIELDS])
        c.append([getattr(n, f) for f in OUT_FIELDS])
    return np.array(py), np.array(c)


def assert_same_outputs(py, c, exact=True):
    if exact and nc.host_dot() is not None:
        np.testing.assert_array_equal(c, py)
    for j, name in enumerate(OUT_FIELDS):
        np.testing.assert_allclose(c[:, j], py[:, j], rtol=0, atol=1e-12 * np.max(np.abs(py[:, j])), err_msg=name)


def test_the_c_step_gives_the_python_outputs_from_the_same_measurements(measured):
    py, c = lockstep(measured.inner.ctrl, measured, measured.inner.horizon)
    assert_same_outputs(py, c)


def test_a_short_preview_at_the_end_of_the_reference(measured):
    """The last periods' previews are padded with the reference's last value (Python: reference_vector)."""
    from pamtwin.run.native_cascade import native_cascade
    ctrl, rows = measured.inner.ctrl, measured.rows
    n = 400
    ref = measured.inner.ref_rad[:n].copy()
    native = native_cascade(ctrl, ref, 300)
    ctrl.reset(*measured.reset_measure)
    native.reset(*measured.reset_measure)
    py, c = [], []
    for k, (t, angle, p1, p2) in enumerate(rows[:n]):
        o = ctrl.step(t, ref[k], angle, p1, p2, ref[k + 1:k + 301])
        m = native.step(k, t, angle, p1, p2)
        py.append([getattr(o, f) for f in OUT_FIELDS])
        c.append([getattr(m, f) for f in OUT_FIELDS])
    assert_same_outputs(np.array(py), np.array(c))


def test_a_second_order_pressure_controller(measured):
    """The C pressure loop's general state-space form (the paper's plant gives a first-order controller)."""
    from controllers import CascadeController, HinfPlant, LMIRegion, synthesize_hinf
    base = measured.inner.ctrl
    lagged = HinfPlant(A=[[0, 0], [200, -200]], B1=[[1, 0], [0, 0]], B2=[[1], [0]], C1=[[-1, 0], [0, 0]],
                       C2=[[0, 1]], D11=[[1, 0], [0, 0]], D12=[[0], [1]], D21=[[0, 1]])   # (37) with a sensor lag
    hinf = synthesize_hinf(lagged, LMIRegion.half_plane(20.0))
    ctrl = CascadeController(base.nominal, dataclasses.replace(base.config, hinf_result=hinf))
    assert "#define PAM_HINF_NX 2\n" in nc.translation_unit(ctrl)
    py, c = lockstep(ctrl, measured, measured.inner.horizon)
    assert_same_outputs(py, c, exact=False)      # the 2x2 state-space sums add in the C's order


def test_one_library_per_design_in_the_cache(measured, tmp_path, monkeypatch):
    monkeypatch.setenv("PAMTWIN_CACHE", str(tmp_path))
    monkeypatch.setattr(nc, "_libs", {})
    ctrl = measured.inner.ctrl
    assert nc.native_cascade(ctrl, measured.inner.ref_rad, 0) is not None
    assert nc.native_cascade(ctrl, measured.inner.ref_rad, 300) is not None     # the same design: no new build
    names = sorted(p.name for p in tmp_path.iterdir())
    assert sorted(n.rsplit(".", 1)[1] for n in names) == ["c", "so"], names    # no temporary left
    assert all(n.startswith("pam_cascade-") for n in names)


@pytest.mark.parametrize("kind", ["pid-cascade", "valve-pid"])
def test_another_controller_type_runs_in_python_by_default(kind):
    sc = load_scenario("square-4bar", [f"controller.type={kind}"], duration_s=0.01)
    p = scenario_params(sc)
    twin = Twin(p)
    try:
        assert prepare(sc, twin, p).native is None
    finally:
        twin.close()


@pytest.mark.parametrize("kind", ["pid-cascade", "valve-pid"])
def test_another_controller_type_is_refused_in_one_line(kind):
    with pytest.raises(ScenarioError) as info:
        record([f"controller.type={kind}", "controller.runtime=native"], duration_s=0.01)
    msg = str(info.value)
    assert "\n" not in msg and "runtime" in msg and kind in msg


def test_a_loop_break_is_refused(measured):
    from controllers.cascade import LoopBreak
    from controllers.errors import ControllerConfigError
    ctrl = measured.inner.ctrl
    old = ctrl.torque_loop.loop_break
    ctrl.torque_loop.loop_break = LoopBreak("torque", [0.0])
    try:
        with pytest.raises(ControllerConfigError, match="loop break"):
            nc.native_cascade(ctrl, measured.inner.ref_rad, 0)
    finally:
        ctrl.torque_loop.loop_break = old


def test_without_a_compiler_the_python_cascade_runs_and_says_so_once(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setenv("PAMTWIN_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(nc, "_libs", {})
    monkeypatch.setattr(nc, "_told", False)
    py, _ = record(["controller.runtime=python"], duration_s=0.5)
    capsys.readouterr()
    runs = [record(["controller.runtime=native"], duration_s=0.5), record(duration_s=0.5)]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "native cascade is unavailable" in err[0] and "Python cascade" in err[0], err
    for arrays, driver in runs:
        assert driver.native is None
        for k in KEYS:
            np.testing.assert_array_equal(arrays[k], py[k])


def test_the_bench_row_gives_the_native_closed_loop_ratio():
    from pamtwin.cli.bench import measure_native_closed_loop, report_native_closed_loop
    from pamtwin.twin import native
    # the module runs only where a C compiler is (pytestmark): there the native kernel must build
    assert native.available(), f"the native kernel did not build with the compiler present: {native.why()}"
    c = measure_native_closed_loop(0.2)
    assert c["native_cascade"] is True
    for name in ("native", "python_cascade", "python"):
        assert c[f"ratio_{name}_closed_loop_logged_to_bare"] > 1.0
    assert c["native_controller_step_us"] < c["python_cascade_controller_step_us"]
    assert "target <= 3x" in report_native_closed_loop(c)


def test_a_non_finite_measurement_fails_as_in_python(measured):
    """A NaN angle: both raise ControllerConfigError; a NaN pressure: both give a NaN valve command."""
    import math

    from controllers.errors import ControllerConfigError
    ctrl, ref = measured.inner.ctrl, measured.inner.ref_rad
    native = nc.native_cascade(ctrl, ref, 300)
    t, angle, p1, p2 = measured.rows[10]
    for step in (lambda: ctrl.step(t, ref[10], math.nan, p1, p2, ref[11:311]),
                 lambda: native.step(10, t, math.nan, p1, p2)):
        with pytest.raises(ControllerConfigError, match="v_rad_s2"):
            step()
    ctrl.reset(*measured.reset_measure)
    native.reset(*measured.reset_measure)
    o = ctrl.step(t, ref[0], angle, math.nan, p2, ref[1:301])
    n = native.step(0, t, angle, math.nan, p2)
    assert math.isnan(o.u1_v) and math.isnan(n.u1_v)
    assert n.u2_v == pytest.approx(o.u2_v, rel=1e-12) and n.p1_ref_pa == pytest.approx(o.p1_ref_pa, rel=1e-12)


def test_a_loop_break_set_after_the_driver_was_built_runs_the_python_cascade():
    """The margin analysis breaks a loop of a built driver's controller: the run must see the break."""
    from controllers.cascade import LoopBreak
    sc = load_scenario("square-4bar", ["controller.runtime=native"], duration_s=0.2)
    p = scenario_params(sc)
    twin = Twin(p)
    try:
        driver = prepare(sc, twin, p)
        assert driver.native is not None
        lb = LoopBreak("torque", [0.1] * 100)
        driver.ctrl.torque_loop.loop_break = lb
        run_loop(twin, driver, 150)
    finally:
        twin.close()
    assert driver.native is None and len(lb.applied) == 150
