"""`pamtwin synth --export`: the deployable cascade (JSON, schema, C99) against the Python controller.

The C step is compiled with the system compiler and replayed over the sensor
samples of a whole closed-loop run of the twin; its outputs must be those of
the Python cascade from the same inputs, to rounding.
"""
from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import os
import pathlib
import re
import shutil
import subprocess

import numpy as np
import pytest

from pamtwin.cli import main
from pamtwin.params import load_params
from pamtwin.run.closed_loop import ControllerSettings

RTOL = 1e-9
MODES = {"free": 0, "shifted_mean": 1, "torque_saturated": 2}
OUT_FIELDS = ("u1_v", "u2_v", "p1_ref_pa", "p2_ref_pa", "tau_ref_nm", "v", "v1_pa_s", "v2_pa_s", "angle_rate_rad_s")
C_FLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-pedantic", "-Werror"]


def synth_args(*argv):
    """The argparse namespace of ``pamtwin synth ARGV``."""
    from pamtwin.cli.main import build_parser
    return build_parser().parse_args(["synth", *argv])


def c_compiler() -> str | None:
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


needs_cc = pytest.mark.skipif(c_compiler() is None, reason="no C compiler (cc, gcc or clang, or $CC) on this "
                                                           "machine: the C export cannot be compiled here")


# ------------------------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """``pamtwin synth --export DIR`` with the default settings, run through the command line."""
    folder = tmp_path_factory.mktemp("export") / "new" / "cascade"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["synth", "--export", str(folder)]) == 0
    return folder, buf.getvalue()


@pytest.fixture(scope="module")
def doc(exported):
    return json.loads((exported[0] / "cascade.json").read_text())


@pytest.fixture(scope="module")
def twin_controller():
    """The controller the twin's closed loop builds by default (square-4bar's settings are the defaults)."""
    from pamtwin.config import build
    from pamtwin.errors import ScenarioError
    from pamtwin.params import load_params
    from pamtwin.run.closed_loop import ControllerSettings, make_controller, nominal_plant
    params = load_params(None)
    cs = build(ControllerSettings, {"type": "cascade"}, "controller", ScenarioError)
    nominal = nominal_plant(params, cs.nominal_payload_kg, False)
    return make_controller(cs, nominal, params.sim.control_dt_s, params.gas.atmospheric_pa)


@pytest.fixture(scope="module")
def run():
    return record_run()


def record_run(name: str = "square-4bar") -> dict:
    """Sensor samples and valve commands of a whole run, as the controller saw and gave them."""
    from pamtwin.run.loop import prepare, run_loop, scenario_params, steps_of
    from pamtwin.run.scenario import load_scenario
    from pamtwin.twin.core import Twin

    class Recording:
        """The scenario's own driver, with what it measured and commanded at each step written down."""

        def __init__(self, inner):
            self.inner, self.rows, self.u = inner, [], []

        def reset(self, twin):
            self.reset_measure = self.inner.measure(twin)   # what the controller is reset on
            self.inner.reset(twin)

        def __call__(self, t, twin):
            self.rows.append((t, *self.inner.measure(twin)))
            cmd = self.inner(t, twin)
            self.u.append(cmd.u_v)
            return cmd

    sc = load_scenario(name)
    p = scenario_params(sc)
    twin = Twin(p)
    try:
        rec = Recording(prepare(sc, twin, p))
        run_loop(twin, rec, steps_of(sc.duration_s, p.sim.control_dt_s))   # the loop of every run
    finally:
        twin.close()
    return {"reset": rec.reset_measure, "rows": np.array(rec.rows), "u": np.array(rec.u),
            "ref": rec.inner.ref_rad.copy(), "horizon": rec.inner.horizon}


def python_outputs(ctrl, run, ref):
    """Step ``ctrl`` over the run's samples with reference ``ref`` (previews are slices of it, as the driver's)."""
    ctrl.reset(*run["reset"])
    n_p = run["horizon"]
    out = []
    for k, (t, angle, p1, p2) in enumerate(run["rows"].tolist()):
        o = ctrl.step(t, ref[k], angle, p1, p2, ref[k + 1:k + 1 + n_p])
        out.append([getattr(o, f) for f in OUT_FIELDS] + [MODES[o.allocation_mode]])
    return np.array(out)


def build_replay(folder: pathlib.Path) -> pathlib.Path:
    exe = folder / "pam_cascade_replay"
    res = subprocess.run([c_compiler(), *C_FLAGS, "pam_cascade.c", "pam_cascade_replay.c", "-lm", "-o", exe.name],
                         cwd=folder, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    return exe


def c_outputs(exe: pathlib.Path, reset, rows, ref, work: pathlib.Path) -> np.ndarray:
    """Run the replay driver; columns as :func:`python_outputs`, then the status."""
    lines = [f"{len(ref)} {len(rows)}", *map(repr, ref.tolist()), " ".join(map(repr, reset))]
    lines += [" ".join(map(repr, r)) for r in rows.tolist()]
    (work / "in.txt").write_text("\n".join(lines) + "\n")
    res = subprocess.run([str(exe), "in.txt", "out.txt"], cwd=work, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    return np.loadtxt(work / "out.txt", ndmin=2)


# ------------------------------------------------------------------------------------------- files and numbers
def test_export_writes_every_file_and_says_so(exported):
    folder, out = exported
    names = ("cascade.json", "cascade.schema.json", "pam_cascade_data.h", "pam_cascade.h", "pam_cascade.c",
             "pam_cascade_replay.c")
    for name in names:
        assert (folder / name).is_file(), name
        assert f"wrote {folder / name}" in out
    assert "gamma" in out                       # the summary is still printed
    assert not list(folder.glob(".*"))          # no temporary file left behind


def test_c_sources_are_the_package_templates(exported):
    from controllers.deploy import TEMPLATE_FILES, template_text
    for name in TEMPLATE_FILES:
        assert (exported[0] / name).read_text() == template_text(name)


class SchemaError(AssertionError):
    pass


def check_schema(node, schema, root, path="$"):
    """A small JSON Schema checker for the keywords ``cascade.schema.json`` uses; unknown keywords fail."""
    known = {"$schema", "$id", "$defs", "title", "description", "$ref", "type", "required", "properties",
             "additionalProperties", "items", "minItems", "const", "enum", "minimum", "maximum", "exclusiveMinimum"}
    unknown = set(schema) - known
    if unknown:
        raise SchemaError(f"{path}: schema keyword(s) {sorted(unknown)} not understood by this checker")
    if "$ref" in schema:
        ref = schema["$ref"]
        assert ref.startswith("#/"), ref
        target = root
        for part in ref[2:].split("/"):
            target = target[part]
        check_schema(node, target, root, path)
    types = {"object": dict, "array": list, "string": str, "boolean": bool, "null": type(None)}
    if "type" in schema:
        allowed = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
        ok = False
        for t in allowed:
            if t == "number":
                ok |= isinstance(node, (int, float)) and not isinstance(node, bool)
            elif t == "integer":
                ok |= isinstance(node, int) and not isinstance(node, bool)
            else:
                ok |= isinstance(node, types[t])
        if not ok:
            raise SchemaError(f"{path}: {node!r} is not of type {allowed}")
    if "const" in schema and node != schema["const"]:
        raise SchemaError(f"{path}: {node!r} is not {schema['const']!r}")
    if "enum" in schema and node not in schema["enum"]:
        raise SchemaError(f"{path}: {node!r} is not one of {schema['enum']}")
    number = isinstance(node, (int, float)) and not isinstance(node, bool)
    if number and "minimum" in schema and not node >= schema["minimum"]:
        raise SchemaError(f"{path}: {node} < {schema['minimum']}")
    if number and "maximum" in schema and not node <= schema["maximum"]:
        raise SchemaError(f"{path}: {node} > {schema['maximum']}")
    if number and "exclusiveMinimum" in schema and not node > schema["exclusiveMinimum"]:
        raise SchemaError(f"{path}: {node} <= {schema['exclusiveMinimum']}")
    if isinstance(node, dict):
        for key in schema.get("required", ()):
            if key not in node:
                raise SchemaError(f"{path}: required key {key!r} missing")
        props = schema.get("properties", {})
        for key, value in node.items():
            if key in props:
                check_schema(value, props[key], root, f"{path}.{key}")
            elif schema.get("additionalProperties", True) is False:
                raise SchemaError(f"{path}: unexpected key {key!r}")
    if isinstance(node, list):
        if len(node) < schema.get("minItems", 0):
            raise SchemaError(f"{path}: fewer than {schema['minItems']} items")
        if "items" in schema:
            for i, item in enumerate(node):
                check_schema(item, schema["items"], root, f"{path}[{i}]")


def test_json_follows_its_schema(exported, doc):
    schema = json.loads((exported[0] / "cascade.schema.json").read_text())
    check_schema(doc, schema, schema)
    # the checker is not vacuous: wrong units, missing numbers and stray keys fail
    bad = json.loads(json.dumps(doc))
    bad["allocation"]["pm_pa"]["unit"] = "bar"
    with pytest.raises(SchemaError, match="pm_pa"):
        check_schema(bad, schema, schema)
    bad = json.loads(json.dumps(doc))
    del bad["gpc"]["K"]
    with pytest.raises(SchemaError, match="'K'"):
        check_schema(bad, schema, schema)
    bad = json.loads(json.dumps(doc))
    bad["pressure_loop"]["Ad"]["value"] = [["x"]]
    with pytest.raises(SchemaError, match="Ad"):
        check_schema(bad, schema, schema)
    bad = json.loads(json.dumps(doc))
    bad["geometry"]["pulley_radius_m"]["value"] = 0.0
    with pytest.raises(SchemaError, match="pulley_radius_m"):
        check_schema(bad, schema, schema)
    bad = json.loads(json.dumps(doc))
    bad["linearization"]["extra"] = 1.0
    with pytest.raises(SchemaError, match="extra"):
        check_schema(bad, schema, schema)


def test_json_follows_its_schema_by_jsonschema(exported, doc):
    import jsonschema   # the test extra's reference validator (test_json_follows_its_schema has its own checker too)
    schema = json.loads((exported[0] / "cascade.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.Draft202012Validator(schema).validate(doc)


def test_every_number_is_the_python_design(doc, twin_controller):
    """Against `pamtwin synth --json` (the printed design) and the controller the twin builds by default."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["synth", "--json"]) == 0
    printed = json.loads(buf.getvalue())
    v = lambda section, key: doc[section][key]["value"]   # noqa: E731
    h, g = printed["hinf"], printed["gpc"]
    for key in ("Ad", "Bd", "Cd", "Dd"):
        assert v("pressure_loop", key) == h[key], key
    assert v("pressure_loop", "sample_time_s") == h["Ts"] == v("rate_filter", "sample_time_s") == 1e-3
    assert doc["sample_time_s"]["value"] == 1e-3
    assert v("pressure_loop", "hinf_gamma") == h["gamma"]
    assert v("gpc", "K") == g["K"] and v("gpc", "horizon") == g["horizon"] == 300
    assert v("gpc", "KF") == g["R"] and v("gpc", "KGp") == g["S"][1:]
    assert v("gpc", "lambda") == g["lambda"] and doc["gpc"]["error_units"] == g["error_units"] == ControllerSettings().gpc_error_units
    assert doc["gpc"]["preview"] is g["preview"] is True

    c = twin_controller
    n, d = c.nominal, c.gpc.design
    assert v("gpc", "K") == d.K.tolist()
    assert v("gpc", "K_sum") == float(np.sum(d.K))
    assert v("gpc", "scale") == d.scale == (1.0 if ControllerSettings().gpc_error_units == "rad" else math.degrees(1.0))
    assert v("gpc", "KF") == (d.K @ d.F).tolist() and v("gpc", "KGp") == (d.K @ d.Gp).tolist()
    assert v("gpc", "v_limit_rad_s2") is None
    assert np.array(v("pressure_loop", "Ad")).tolist() == c.torque_loop.loop1.A.tolist()
    assert np.array(v("pressure_loop", "Dd")).tolist() == c.torque_loop.loop2.D.tolist()
    assert doc["pressure_loop"]["feedforward"] is ControllerSettings().pressure_feedforward
    assert v("rate_filter", "a") == 1.0 - math.exp(-2.0 * math.pi * 50.0 * 1e-3) == c.rate_filter.a
    assert v("computed_torque", "inertia_kg_m2") == n.inertia_kg_m2
    arm = load_params().arm
    assert v("computed_torque", "mass_kg") == n.mass_kg == arm.arm_mass_kg + arm.pulley_mass_kg + ControllerSettings().nominal_payload_kg
    assert v("computed_torque", "com_distance_m") == n.com_distance_m
    assert v("computed_torque", "gravity_m_s2") == n.gravity_m_s2 == 9.81
    assert v("geometry", "pulley_radius_m") == n.pulley_radius_m == 0.06
    assert v("geometry", "length_at_zero_m") == n.length_at_zero_m == 0.405
    assert v("allocation", "pm_pa") == c.torque_loop.allocator.pm_pa == 101325.0 + 4.0e5
    assert v("allocation", "p_min_pa") == c.torque_loop.allocator.p_min_pa == 101325.0 + 0.1e5
    assert v("allocation", "p_max_pa") == c.torque_loop.allocator.p_max_pa == n.supply_pa - 0.1e5
    assert v("allocation", "atmospheric_pa") == n.atmospheric_pa
    assert v("allocation", "force_coeffs") == list(n.force_coeffs)
    li = doc["linearization"]
    assert li["volume_coeffs"]["value"] == list(n.volume_coeffs)
    assert li["valve_phi_coeffs"]["value"] == list(n.valve_phi_coeffs)
    assert li["valve_psi_coeffs"]["value"] == list(n.valve_psi_coeffs)
    assert li["extra_volume_m3"]["value"] == n.extra_volume_m3 == 0.0     # nominal_tube off
    assert li["gamma"]["value"] == n.gamma and li["temperature_k"]["value"] == n.temperature_k
    assert li["gas_constant_j_kg_k"]["value"] == n.gas_constant_j_kg_k
    assert li["inv_gamma_r_t"]["value"] == 1.0 / (n.gamma * n.gas_constant_j_kg_k * n.temperature_k)
    assert (li["psi_floor_kg_s_v"]["value"], li["u_min_v"]["value"], li["u_max_v"]["value"]) == (
        c.torque_loop.fl.psi_floor_kg_s_v, c.torque_loop.fl.u_min_v, c.torque_loop.fl.u_max_v)
    # dV/ds from its coefficients is the nominal plant's derivative
    s = np.linspace(0.3, 0.5, 7)
    dv = sum(ci * s ** i for i, ci in enumerate(li["dvolume_coeffs"]["value"]))
    np.testing.assert_allclose(dv, n.dvolume_ds_m2(s), rtol=1e-14)


def test_export_config_is_the_twins(twin_controller):
    from pamtwin.cli.synth import cascade_controller, design
    mine = cascade_controller(design(synth_args()))
    assert dataclasses.replace(mine.config, hinf_result=None) == dataclasses.replace(twin_controller.config,
                                                                                     hinf_result=None)
    assert mine.nominal == twin_controller.nominal


def test_c_header_holds_the_json_numbers(exported, doc):
    text = (exported[0] / "pam_cascade_data.h").read_text()

    def scalar(name):
        return float(re.search(rf"static const double {name} = ([^;]+);", text).group(1))

    def array(name):
        body = re.search(rf"static const double {name}\[\d+\] = \{{([^}}]*)\}};", text).group(1)
        return [float(x) for x in body.replace("\n", " ").split(",")]

    v = lambda section, key: doc[section][key]["value"]   # noqa: E731
    assert array("pam_gpc_K") == v("gpc", "K")
    assert array("pam_gpc_KF") == v("gpc", "KF") and array("pam_gpc_KG") == v("gpc", "KGp")
    assert array("pam_force_coeffs") == v("allocation", "force_coeffs")
    assert array("pam_volume_coeffs") == v("linearization", "volume_coeffs")
    assert array("pam_valve_psi_coeffs") == v("linearization", "valve_psi_coeffs")
    assert array("pam_hinf_Ad") == [x for row in v("pressure_loop", "Ad") for x in row]
    assert scalar("pam_hinf_Dd") == v("pressure_loop", "Dd")[0][0]
    assert scalar("pam_inv_gamma_r_t") == v("linearization", "inv_gamma_r_t")
    assert scalar("pam_psi_floor_kg_s_v") == v("linearization", "psi_floor_kg_s_v")
    assert scalar("pam_p_max_pa") == v("allocation", "p_max_pa")
    assert f"#define PAM_GPC_N {v('gpc', 'horizon')}\n" in text


# ------------------------------------------------------------------------------------------- the C step
@pytest.fixture(scope="module")
def replay(exported):
    """The C step's replay harness, built (the tests that use it are marked needs_cc)."""
    return build_replay(exported[0])


#: Outputs that are differences of large terms: the pressure loops' v = K (p - p_ref) + dp_ref/dt, whose
#: feedforward divides the change of a reference of ~5e5 Pa by Ts = 1 ms, so it carries the references'
#: absolute rounding (a few 1e-10 Pa) times 1000.  They are compared normwise, max|c - py| <= RTOL max|py|
#: over the run; every other output sample by sample, |c - py| <= RTOL |py|.  The GPC's acceleration ``v``
#: is one too: ``scale (K w - K f)`` with the degree reading's terms 57.3 times larger than the output,
#: so near its zero crossings the last bits of the sum are relative errors of 1e-9 and more.
NORMWISE = ("v1_pa_s", "v2_pa_s", "v")


def assert_same_outputs(c, py):
    assert c.shape == (len(py), len(OUT_FIELDS) + 2)
    np.testing.assert_array_equal(c[:, -1], 0)                    # every step returned PAM_OK
    np.testing.assert_array_equal(c[:, -2], py[:, -1])            # allocation mode
    for j, name in enumerate(OUT_FIELDS):
        atol = RTOL * np.max(np.abs(py[:, j])) if name in NORMWISE else 0.0
        np.testing.assert_allclose(c[:, j], py[:, j], rtol=0.0 if name in NORMWISE else RTOL, atol=atol,
                                   err_msg=name)


@needs_cc
def test_c_step_reproduces_the_python_cascade_over_a_whole_run(replay, run, exported, doc, tmp_path):
    from pamtwin.cli.synth import cascade_controller, design
    ctrl = cascade_controller(design(synth_args()))
    py = python_outputs(ctrl, run, run["ref"])
    # the exported controller from the run's sensor samples gives the run's commands, bit for bit
    np.testing.assert_array_equal(py[:, :2], run["u"])
    u = run["u"]
    # the valve-centre compensation's two sides are exercised (saturation: the allocation-mode test)
    assert doc["linearization"]["valve_curve_v"]["value"] and np.any((u > 0) & (u < 5)) and np.any((u > 5) & (u < 10))
    c = c_outputs(replay, run["reset"], run["rows"], run["ref"], tmp_path)
    assert_same_outputs(c, py)


@needs_cc
def test_c_step_with_a_short_preview_and_none(replay, run, tmp_path):
    """The reference ends with the run: the last previews are padded, the very last sample has none."""
    from pamtwin.cli.synth import cascade_controller, design
    n = 1200
    rows, ref = run["rows"][:n], run["ref"][:n]
    sub = dict(run, rows=rows)
    py = python_outputs(cascade_controller(design(synth_args())), sub, ref)
    c = c_outputs(replay, run["reset"], rows, ref, tmp_path)
    assert_same_outputs(c, py)


@needs_cc
def test_c_step_with_other_settings(run, tmp_path):
    """Degrees in the GPC, a clipped v, no preview, no pressure feedforward, a nominal plant with the tube."""
    from controllers.deploy import export_cascade
    from pamtwin.cli.synth import cascade_controller, design
    args = synth_args("--error-units", "deg", "--horizon", "60", "--set", "controller.v_limit_rad_s2=40",
                      "--set", "controller.preview=false", "--set", "controller.pressure_feedforward=false",
                      "--set", "controller.nominal_tube=true", "--set", "line.tube_length_m=2",
                      "--region", "halfplane:-50")
    ctrl = cascade_controller(design(args))
    export_cascade(ctrl, tmp_path)
    doc = json.loads((tmp_path / "cascade.json").read_text())
    assert doc["gpc"]["scale"]["value"] == 180.0 / math.pi and doc["gpc"]["v_limit_rad_s2"]["value"] == 40.0
    assert doc["linearization"]["extra_volume_m3"]["value"] > 0
    exe = build_replay(tmp_path)
    n = 3000
    rows, ref = run["rows"][:n], run["ref"][:n + 100]
    sub = dict(run, rows=rows, horizon=60)
    py = python_outputs(ctrl, sub, ref)
    assert np.any(np.abs(py[:, OUT_FIELDS.index("v")]) == 40.0)   # the clip acts
    c = c_outputs(exe, run["reset"], rows, ref, tmp_path)
    assert_same_outputs(c, py)


@needs_cc
def test_c_step_with_a_second_order_pressure_controller(run, twin_controller, tmp_path):
    """The C pressure loop's general state-space form (the paper's plant gives a first-order controller)."""
    from controllers import CascadeController, HinfPlant, LMIRegion, synthesize_hinf
    from controllers.deploy import export_cascade
    lagged = HinfPlant(A=[[0, 0], [200, -200]], B1=[[1, 0], [0, 0]], B2=[[1], [0]], C1=[[-1, 0], [0, 0]],
                       C2=[[0, 1]], D11=[[1, 0], [0, 0]], D12=[[0], [1]], D21=[[0, 1]])   # (37) with a sensor lag
    hinf = synthesize_hinf(lagged, LMIRegion.half_plane(20.0))
    ctrl = CascadeController(twin_controller.nominal, dataclasses.replace(twin_controller.config, hinf_result=hinf))
    export_cascade(ctrl, tmp_path)
    assert "#define PAM_HINF_NX 2\n" in (tmp_path / "pam_cascade_data.h").read_text()
    exe = build_replay(tmp_path)
    n = 1500
    rows, ref = run["rows"][:n], run["ref"][:n + 301]
    py = python_outputs(ctrl, dict(run, rows=rows), ref)
    c = c_outputs(exe, run["reset"], rows, ref, tmp_path)
    assert_same_outputs(c, py)


@needs_cc
def test_c_step_in_every_allocation_mode(replay, run, tmp_path):
    """A held arm under a reference step of 40 deg: the torque demand grows until the allocation saturates."""
    from pamtwin.cli.synth import cascade_controller, design
    n = 400
    angle0, p1, p2 = run["reset"]
    rows = np.array([[k * 1e-3, angle0 + 1e-5 * k, p1 + 10.0 * k, p2 - 10.0 * k] for k in range(n)])
    ref = np.concatenate([np.full(50, angle0), np.full(n + 350, angle0 + math.radians(40.0))])
    sub = dict(run, rows=rows)
    py = python_outputs(cascade_controller(design(synth_args())), sub, ref)
    assert set(py[:, -1]) == {0, 1, 2}
    assert np.any(py[:, :2] == 0.0)      # a saturated valve too
    c = c_outputs(replay, run["reset"], rows, ref, tmp_path)
    assert_same_outputs(c, py)


@needs_cc
def test_c_step_reports_what_python_refuses(replay, run, tmp_path):
    """Where the Python cascade raises (non-finite angle, a muscle outside its force law), the C step says so."""
    from controllers import ControllerConfigError
    from pamtwin.cli.synth import cascade_controller, design
    ctrl = cascade_controller(design(synth_args()))
    ref = run["ref"][:400]
    t, angle, p1, p2 = run["rows"][0]
    for bad_angle, status in ((math.nan, 1), (1.25, 2)):   # 1.25 rad: s1 = 0.33 m, g(s1) <= 0
        ctrl.reset(*run["reset"])
        with pytest.raises(ControllerConfigError):
            ctrl.step(t, ref[0], bad_angle, p1, p2, ref[1:301])
        rows = np.array([[t, bad_angle, p1, p2]])
        c = c_outputs(replay, run["reset"], rows, ref, tmp_path)
        assert c[0, -1] == status
        assert np.isnan(c[0, 0]) and np.isnan(c[0, 1])            # no valve command to apply


# ------------------------------------------------------------------------------------------- command line
def test_bad_export_folder_is_one_line_exit_2(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    for target in (afile, afile / "sub"):
        assert main(["synth", "--export", str(target)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--export" in err and str(target) in err and "Traceback" not in err
    assert afile.read_text() == "x"
    assert main(["synth", "--export", ""]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "empty folder name" in err


def _unwritable_folder(tmp_path):
    """A folder this process cannot write into: a read-only one of its own, or, as root (who may write
    anywhere), a process folder of /proc, which the kernel keeps unwritable even for root."""
    if not (hasattr(os, "geteuid") and os.geteuid() == 0):
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        return ro
    proc = pathlib.Path("/proc/1")
    if proc.is_dir() and not os.access(proc, os.W_OK):
        return proc
    pytest.skip("running as root with no folder that root cannot write into (no /proc)")


def test_unwritable_export_folder_is_one_line_exit_2(tmp_path, capsys):
    ro = _unwritable_folder(tmp_path)
    try:
        for target in (ro, ro / "sub"):
            assert main(["synth", "--export", str(target)]) == 2
            err = capsys.readouterr().err
            assert err.count("\n") == 1 and "not writable" in err
    finally:
        if ro.is_relative_to(tmp_path):
            ro.chmod(0o700)


def test_export_of_another_controller_type_is_refused(tmp_path, capsys):
    assert main(["synth", "--export", str(tmp_path / "new"), "--set", "controller.type=pid-cascade"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "controller.type" in err and "cascade" in err
    assert list(tmp_path.iterdir()) == []          # the folder is made only to write into it


def test_a_failed_write_leaves_no_partial_file(twin_controller, tmp_path, monkeypatch):
    """A failure before or while renaming leaves the folder as it was: no partial file, no temporary file."""
    import controllers.deploy as deploy
    (tmp_path / "pam_cascade.c").write_text("old")
    real = deploy.template_text

    def failing(name):
        if name == "pam_cascade.c":
            raise OSError(28, "No space left on device")
        return real(name)

    monkeypatch.setattr(deploy, "template_text", failing)
    with pytest.raises(OSError):
        deploy.export_cascade(twin_controller, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pam_cascade.c"]   # nothing written before the texts
    assert (tmp_path / "pam_cascade.c").read_text() == "old"

    def failing_replace(src, dst):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(deploy, "template_text", real)
    monkeypatch.setattr(deploy.os, "replace", failing_replace)
    with pytest.raises(OSError):
        deploy.export_cascade(twin_controller, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pam_cascade.c"]   # no temporary file left
    assert (tmp_path / "pam_cascade.c").read_text() == "old"


def test_json_flag_keeps_stdout_one_document(tmp_path, capsys):
    assert main(["synth", "--json", "--horizon", "150", "--export", str(tmp_path)]) == 0
    cap = capsys.readouterr()
    printed = json.loads(cap.out)
    assert f"wrote {tmp_path / 'cascade.json'}" in cap.err
    doc = json.loads((tmp_path / "cascade.json").read_text())
    assert doc["gpc"]["K"]["value"] == printed["gpc"]["K"] and doc["gpc"]["horizon"]["value"] == 150
