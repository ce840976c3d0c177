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
