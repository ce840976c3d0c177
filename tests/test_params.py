"""Parameter and scenario validation: one clear line naming the field and what is allowed."""

import pytest
import yaml

from pamtwin import ParameterError, ScenarioError, load_params
from pamtwin.params import DEFAULT_PARAMS, params_from_dict
from pamtwin.run.scenario import load_scenario


def raw():
    return yaml.safe_load(open(DEFAULT_PARAMS))


def test_default_file_loads_into_frozen_objects():
    p = load_params()
    assert p.arm.pulley_radius_m == 0.06 and p.valve.model == "iso6358"
    with pytest.raises(Exception):
        p.arm.pulley_radius_m = 1.0


@pytest.mark.parametrize("mutate,match", [
    (lambda r: r["arm"].update(pulley_radus_m=0.1), r"arm.pulley_radus_m: unknown key; did you mean 'pulley_radius_m'"),
    (lambda r: r["arm"]["pulley_radius_m"].update(value=0.0), r"arm.pulley_radius_m = 0.0: must be > 0"),
    (lambda r: r["arm"]["arm_mass_kg"].update(value=-1.0), r"arm.arm_mass_kg = -1.0: must be > 0"),
    (lambda r: r["arm"]["payload_kg"].update(value=float("nan")), r"arm.payload_kg = nan: must be finite"),
    (lambda r: r["gas"]["gamma"].update(value="fast"), r"gas.gamma = 'fast': must be a number"),
    (lambda r: r["gas"].pop("gamma"), r"gas.gamma: required key is missing"),
    (lambda r: r["valve"].update(model="magic"), r"valve.model = 'magic': must be one of iso6358, polynomial"),
    (lambda r: r["arm"]["pulley_radius_m"].update(unit="mm"), r"arm.pulley_radius_m unit = 'mm': must be 'm'"),
    (lambda r: r["muscle"]["volume_coeffs"].update(value=[1, 2]), r"muscle.volume_coeffs .*must have 4 entries"),
    (lambda r: r["arm"]["angle_limit_rad"].update(value=1.4), r"arm.angle_limit_rad = 1.4: muscle lengths"),
])
def test_bad_parameters_name_field_and_rule(mutate, match):
    r = raw()
    mutate(r)
    with pytest.raises(ParameterError, match=match) as ei:
        params_from_dict(r)
    assert "\n" not in str(ei.value)


def test_override_of_unknown_key_suggests_nearest():
    with pytest.raises(ParameterError, match="did you mean 'payload_kg'"):
        load_params(overrides={"arm.payload_kgs": 1.0})


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ParameterError, match="file not found"):
        load_params(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("gas: [1, 2\narm: {")
    with pytest.raises(ParameterError, match=r"malformed YAML \(line"):
        load_params(bad)


def test_yaml_python_tags_are_rejected_not_executed(tmp_path):
    evil = tmp_path / "evil.yaml"
    marker = tmp_path / "pwned"
    evil.write_text(f"gas: !!python/object/apply:os.system ['touch {marker}']\n")
    with pytest.raises(ParameterError, match="malformed YAML"):
        load_params(evil)
    assert not marker.exists()


def test_scenario_errors():
    with pytest.raises(ScenarioError, match="not a bundled name or a file"):
        load_scenario("no-such-scenario")
    with pytest.raises(ScenarioError, match="duration_s = -1.0: must be > 0"):
        load_scenario("open-loop-steps", duration_s=-1.0)
    with pytest.raises(ScenarioError, match="unknown key 'durations'; did you mean 'duration_s'"):
        load_scenario("open-loop-steps", ["durations=3"])
    sc = load_scenario("open-loop-steps", ["initial.angle_deg=2.5", "params.arm.payload_kg=1"])
    assert sc.initial.angle_deg == 2.5 and sc.params["arm.payload_kg"] == 1


def test_set_values_are_yaml_scalars_never_evaluated():
    sc = load_scenario("open-loop-steps", ["description=__import__('os').getcwd()"])
    assert sc.description == "__import__('os').getcwd()"
    sc = load_scenario("open-loop-steps", ["params.valve.sonic_conductance_m3_s_pa=3e-8"])
    assert sc.params["valve.sonic_conductance_m3_s_pa"] == 3e-8


@pytest.mark.parametrize("change,match", [
    ({"payload": {"changes": [{"t_s": 1.0, "mass_kg": 60}]}}, r"^payload.changes\[0\].mass_kg = 60: must be <= 50"),
    ({"payload": {"changes": {"t_s": 1.0}}}, r"^payload.changes = .*: must be a list of mappings with t_s, mass_kg$"),
    ({"payload": {"mas_kg": 1}}, r"^payload.mas_kg: unknown key; did you mean 'mass_kg'"),
    ({"initial": {"pressures_bar_gauge": [1, "x"]}}, r"^initial.pressures_bar_gauge\[1\] = 'x': must be a number"),
    ({"valves": 3}, r"^valves = 3: must be a list$"),
    ({"valves": []}, r"^valves: an open-loop scenario needs one valve signal per muscle"),
    ({"valves": [{"type": "constant", "value": 5}, {"type": "mirror", "of": -1}]}, r"^valves\[1\].of = -1: must be >= 0"),
    ({"kind": "closed-loop"}, r"^reference: a closed-loop scenario needs"),
    ({"controller": [1]}, r"^controller = \[1\]: must be a mapping"),
    ({"raw": {}}, r"^raw: unknown key"),          # set by the program, not by a file
    ({"base_dir": "/"}, r"^base_dir: unknown key"),
])
def test_scenario_fields_are_checked_by_the_one_builder(change, match):
    from pamtwin.run.scenario import scenario_from_dict
    base = {"name": "x", "kind": "open-loop", "duration_s": 1.0, "valves": [5.0, 5.0]}
    with pytest.raises(ScenarioError, match=match) as ei:
        scenario_from_dict({**base, **change})
    assert "\n" not in str(ei.value)


def test_scenario_builds_typed_payload_changes_and_flat_params():
    from pamtwin.run.scenario import PayloadChange, scenario_from_dict
    sc = scenario_from_dict({"name": "x", "kind": "open-loop", "duration_s": 1.0, "valves": [5, 5],
                             "payload": {"changes": [{"t_s": 0.5, "mass_kg": 1}]},
                             "params": {"arm": {"payload_kg": 1.0}}})
    assert sc.payload.changes == (PayloadChange(0.5, 1.0),) and sc.payload.mass_kg is None
    assert sc.params == {"arm.payload_kg": 1.0} and sc.raw["valves"] == [5, 5]


@pytest.mark.parametrize("text,match", [
    ("noequals", r"^--set 'noequals': must be key=value$"),
    ("=1", r"^--set '=1': must be key=value$"),
    ("initial.angle_dg=1", r"^initial.angle_dg: unknown key; did you mean 'angle_deg'"),
])
def test_scenario_set_options(text, match):
    with pytest.raises(ScenarioError, match=match):
        load_scenario("open-loop-steps", [text])


def test_parse_key_value_is_the_one_splitter():
    from pamtwin.config import parse_key_value
    assert parse_key_value("a.b = c=d ", "--set", ScenarioError) == ("a.b", "c=d")
    assert parse_key_value("x=", "--map", ScenarioError) == ("x", "")
    with pytest.raises(ParameterError, match=r"^--units 'deg': must be COLUMN=UNIT, e.g. angle=deg$"):
        parse_key_value("deg", "--units", ParameterError, "COLUMN=UNIT", ", e.g. angle=deg")
