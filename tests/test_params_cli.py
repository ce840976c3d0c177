"""`pamtwin params from-datasheet`: the datasheet route of an installed package, with the output rules of every
command (an input is never overwritten; beside, then renamed; bad input is one line and exit 2)."""
import json
import pathlib

import pytest
import yaml

from pamtwin.cli import main
from pamtwin.params import DEFAULT_PARAMS, load_params

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHEET = ROOT / "docs" / "examples" / "mas20-mpye5-datasheet.yaml"


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    d = tmp_path_factory.mktemp("params")
    sheet = d / "sheet.yaml"
    sheet.write_text(SHEET.read_text())
    assert main(["params", "from-datasheet", str(sheet), "-o", str(d / "params.yaml")]) == 0
    return d


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("pamtwin: error: "), err
    return err


@pytest.mark.parametrize("argv", [["params", "--help"], ["params", "from-datasheet", "--help"]])
def test_it_answers_help(argv, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "from-datasheet" in out


def test_params_without_a_subcommand_is_one_line_and_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["params"])
    assert e.value.code == 2
    assert "from-datasheet" in one_line_error(capsys)


def test_the_file_it_writes_runs(written, capsys):
    out = written / "params.yaml"
    assert out.read_text().startswith("# pamtwin parameters from ")
    p = load_params(out)
    assert p.muscle.rest_length_m == 0.45 and p.valve.critical_pressure_ratio == 0.23
    raw = yaml.safe_load(out.read_text())
    assert raw["muscle"]["force_coeffs"]["source"].startswith("datasheet FESTO MAS-20-450N")
    assert not [f for f in written.iterdir() if f.name.endswith(".part")]     # nothing left beside it
    capsys.readouterr()
    assert main(["run", "--params", str(out), "--duration", "0.5", "-o", str(written / "run.mcap"), "-q"]) == 0
    assert "0.500 s simulated" in capsys.readouterr().out


def test_the_tool_is_the_same_command(written, tmp_path):
    import importlib.util
    spec = importlib.util.spec_from_file_location("from_datasheet_tool", ROOT / "tools" / "from_datasheet.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    assert tool.main([str(written / "sheet.yaml"), "-o", str(tmp_path / "p.yaml")]) == 0
    assert (tmp_path / "p.yaml").read_text() == (written / "params.yaml").read_text()


@pytest.mark.parametrize("which", ["datasheet", "base"])
def test_an_input_is_never_overwritten(written, which, capsys):
    sheet = written / "sheet.yaml"
    base = written / "base.yaml"
    base.write_text(DEFAULT_PARAMS.read_text())
    target = sheet if which == "datasheet" else base
    before = target.read_bytes()
    assert main(["params", "from-datasheet", str(sheet), "--params", str(base), "-o", str(target)]) == 2
    assert "is an input of this command" in one_line_error(capsys)
    assert target.read_bytes() == before


BAD = [
    ({"muscle": {"nominal_length_m": -1}}, "muscle.nominal_length_m = -1: must be > 0"),
    ({"muscle": {"max_contraction": 1.5}}, "muscle.max_contraction = 1.5: must be <= 0.9"),
    ({"muscle": {"volume_points": [[0.45, 3.4e-4], [0.33, 1.4e-4]]}}, "muscle.volume_points"),
    ({"muscle": {"force_curves": [{"pressure_bar": 2, "points": [[0.4, 10]]}]}},
     "muscle.force_curves[0].points[0] = [0.4, 10.0]: contraction 0.4 must be >= 0 and <= max_contraction (0.25)"),
    ({"muscle": {"force_curves": [{"pressure_bar": 0, "points": [[0.0, 10]]}]}},
     "muscle.force_curves[0].pressure_bar = 0: must be > 0"),
    ({"valve": {"critical_pressure_ratio": "high"}}, "valve.critical_pressure_ratio = 'high': must be a number"),
    ({"valve": {"nominal_flow_l_min": 700}}, "valve: needs exactly one of sonic_conductance_l_s_bar"),
    ({"valve": {"sonic_conductance_l_s_bar": None, "nominal_flow_l_min": None}}, "valve: needs exactly one of"),
    ({"valv": {}}, "valv: unknown key; did you mean 'valve'?"),
]


def deep_update(d: dict, u: dict) -> dict:
    for k, v in u.items():
        d[k] = deep_update(dict(d[k]), v) if isinstance(v, dict) and isinstance(d.get(k), dict) else v
    return d


@pytest.mark.parametrize("change, words", BAD, ids=[w.split(" ")[0] for _, w in BAD])
def test_bad_input_is_one_line_naming_the_key_and_exit_2(tmp_path, capsys, change, words):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(deep_update(yaml.safe_load(SHEET.read_text()), change)))
    out = tmp_path / "out.yaml"
    out.write_text("# an earlier file\n")
    assert main(["params", "from-datasheet", str(bad), "-o", str(out)]) == 2
    err = one_line_error(capsys)
    assert f"{bad}: " in err and words in err, err
    assert out.read_text() == "# an earlier file\n"                      # left as it was
    assert sorted(f.name for f in tmp_path.iterdir()) == ["bad.yaml", "out.yaml"]


def test_a_missing_file_and_a_missing_section_are_one_line(tmp_path, capsys):
    assert main(["params", "from-datasheet", str(tmp_path / "none.yaml"), "-o", str(tmp_path / "o.yaml")]) == 2
    assert "file not found" in one_line_error(capsys)
    (tmp_path / "empty.yaml").write_text("{}\n")
    assert main(["params", "from-datasheet", str(tmp_path / "empty.yaml"), "-o", str(tmp_path / "o.yaml")]) == 2
    assert "needs a muscle or a valve section" in one_line_error(capsys)
    assert main(["params", "from-datasheet", str(SHEET), "-o", str(tmp_path / "no" / "o.yaml")]) == 2
    assert "does not exist" in one_line_error(capsys)
    assert not (tmp_path / "o.yaml").exists()


def test_a_valve_by_its_nominal_flow_and_json(tmp_path, capsys):
    sheet = tmp_path / "valve.yaml"
    sheet.write_text(yaml.safe_dump({"valve": {"name": "V", "nominal_flow_l_min": 700, "critical_pressure_ratio": 0.3,
                                               "supply_bar": 6}}))
    capsys.readouterr()
    assert main(["params", "from-datasheet", str(sheet), "-o", str(tmp_path / "v.yaml"), "--profile", "ideal",
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["output"] == str(tmp_path / "v.yaml") and doc["fit"]["nominal_flow_l_min"] == pytest.approx(700)
    p = load_params(tmp_path / "v.yaml")
    assert p.valve.sonic_conductance_m3_s_pa == pytest.approx(doc["fit"]["conductance_m3_s_pa"], rel=1e-12)
    assert p.valve.supply_pa == pytest.approx(p.gas.atmospheric_pa + 6e5)
    assert p.muscle == load_params(ROOT / "models" / "testbed" / "params" / "ideal.yaml").muscle     # the rest is the base's


def test_the_package_route_needs_no_checkout():
    import ast

    import pamtwin.datasheet as ds
    assert pathlib.Path(ds.__file__).parent == ROOT / "pamtwin"      # inside the package the wheel ships
    tree = ast.parse(pathlib.Path(ds.__file__).read_text())
    imported = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert imported <= {"__future__", "dataclasses", "math", "typing", "numpy", "scipy", "yaml", "pamtwin"}, imported


def test_the_datasheet_in_models_readme_is_the_example_file():
    """models/testbed/README.md shows the example datasheet inline (so its block runs in an empty folder): the same numbers."""
    text = (ROOT / "models" / "testbed" / "README.md").read_text()
    block = text.split("*Saved as `mas20-mpye5-datasheet.yaml`:*", 1)[1].split("```yaml\n", 1)[1].split("```", 1)[0]
    assert yaml.safe_load(block) == yaml.safe_load(SHEET.read_text())
