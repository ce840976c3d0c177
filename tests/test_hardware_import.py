"""Hardware import/export: units, time base, resampling, gaps, missing fields, bad inputs (one line, exit 2)."""
import math

import numpy as np
import pytest

from pamtwin.log.csvio import HardwareImportError, export_csv, import_csv, read_table, unit_factor
from pamtwin.log import read_log

ATM = 101325.0


def _write(tmp_path, text, name="rec.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _one_line_error(proc):
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


@pytest.mark.parametrize("unit,x,si", [
    ("bar", 3.0, 3e5 + ATM), ("bar_abs", 3.0, 3e5), ("kPa", 365.0, 365e3 + ATM), ("kPa_abs", 365.0, 365e3),
    ("Pa", 1000.0, 1000.0 + ATM), ("Pa_abs", 1000.0, 1000.0), ("psi", 10.0, 68947.57293168361 + ATM),
    ("psi_abs", 10.0, 68947.57293168361), ("MPa", 0.5, 5e5 + ATM),
])
def test_pressure_units_gauge_and_absolute(unit, x, si):
    scale, off = unit_factor(unit, "p1_pa", ATM, "test")
    assert scale * x + off == pytest.approx(si, rel=1e-12)


@pytest.mark.parametrize("field,unit,x,si", [
    ("angle_rad", "deg", 180.0, math.pi), ("angle_rad", "m@0.006875", 0.006875, 1.0),
    ("angle_rad", "mm@0.5", 500.0, 1.0), ("velocity_rad_s", "m/s@0.01", 0.02, 2.0),
    ("velocity_rad_s", "deg/s", 90.0, math.pi / 2), ("t_s", "ms", 1500.0, 1.5), ("t_s", "us", 1e6, 1.0),
    ("u1_v", "mV", 5000.0, 5.0), ("tau_ext_nm", "N@0.006875", 100.0, 0.6875), ("s1_m", "mm", 405.0, 0.405),
])
def test_other_units(field, unit, x, si):
    scale, off = unit_factor(unit, field, ATM, "test")
    assert scale * x + off == pytest.approx(si, rel=1e-12)


def test_unknown_or_wrong_kind_unit_is_an_error():
    with pytest.raises(HardwareImportError, match="unknown unit 'furlong'"):
        unit_factor("furlong", "angle_rad", ATM, "--units x=furlong")
    with pytest.raises(HardwareImportError, match="is a time unit, but p1_pa is a pressure"):
        unit_factor("ms", "p1_pa", ATM, "--units p=ms")


def test_headerless_semicolon_file_with_labview_thousands_dots(tmp_path):
    # the zillen air-chamber layout: time_ms;pressure_V;pressure_bar, '.' as thousands separator
    p = _write(tmp_path, "0.000;3.8;7.646\r\n101.000;3.8;7.640\r\n1.003.000;3.8;7.650\r\n1.103.000;3.8;7.652\r\n")
    tab = read_table(p)
    assert not tab.has_header and tab.names == ["1", "2", "3"]
    res = import_csv(p, {"1": "t_s", "3": "p1_pa"}, {"1": "ms", "3": "bar"}, None)
    t = res.info
    assert t["samples_in"] == 4 and t["resampled"]  # 0.1 s, 0.9 s gap: irregular
    assert t["gaps_s"] and t["gaps_s"][0] == pytest.approx([0.101, 1.003])
    assert res.signals["gap"].sum() > 0


def test_resampling_gaps_missing_cells_and_fill_rules(tmp_path):
    t = np.concatenate([np.arange(0, 0.5, 0.01), np.arange(0.8, 1.0, 0.01)])  # a 0.3 s gap
    t = t + np.where(np.arange(len(t)) % 2, 0.002, 0.0)  # jitter -> irregular
    ang = np.sin(2 * np.pi * t)
    lines = ["time_ms,angle_deg,p_bar,u"] + [f"{1e3 * a:.3f},{math.degrees(b):.9f},{2.0 + a:.6f},{5 + (a > .3):.1f}"
                                          for a, b in zip(t, ang)]
    lines[10] = lines[10].split(",")[0] + ",," + ",".join(lines[10].split(",")[2:])  # a missing cell
    p = _write(tmp_path, "\n".join(lines) + "\n")
    out = tmp_path / "r.mcap"
    res = import_csv(p, {"time_ms": "t_s", "angle_deg": "angle_rad", "p_bar": "p1_pa", "u": "u1_v"},
                     {"time_ms": "ms", "angle_deg": "deg", "p_bar": "bar"}, out)
    info = res.info
    assert info["resampled"] and info["period_s"] == pytest.approx(0.01, rel=0.25)
    assert info["missing_cells"] == {"angle_rad": 1}
    log = read_log(out)
    assert log.source == "hardware" and log.status == "complete"
    s = log.signals
    g = s["gap"] > 0.5
    inside = (s["t_s"] > 0.5) & (s["t_s"] < 0.79)
    assert g[inside].all() and g.sum() < inside.sum() + 6
    assert np.diff(s["t_s"]) == pytest.approx(np.full(len(s["t_s"]) - 1, info["period_s"]))
    assert np.array_equal(s["angle_ref_rad"], s["angle_rad"])       # contract: ref = angle where none
    assert np.array_equal(s["p1_ref_pa"], s["p1_pa"])
    assert s["p1_pa"][0] == pytest.approx(2e5 + ATM)
    assert set(np.unique(s["u1_v"])) <= {5.0, 6.0}                  # commands are held, not interpolated
    for f in ("p2_pa", "f1_n", "f2_n", "u2_v", "velocity_rad_s", "payload_kg"):
        assert f not in s or np.isnan(s[f]).all()                  # absent -> NaN (JSON null)
    assert log.json_meta("scenario")["import"]["gap_samples"] == int(g.sum())


def test_gap_policy_nan_and_slicing(tmp_path):
    t = np.concatenate([np.arange(0, 1, 0.01), np.arange(1.5, 3, 0.01)])
    p = _write(tmp_path, "t,p\n" + "".join(f"{a:.4f},{3e5 + a:.3f}\n" for a in t))
    res = import_csv(p, {"t": "t_s", "p": "p1_pa"}, None, None, gap_policy="nan", start_s=0.5, duration_s=1.5)
    s = res.signals
    assert s["t_s"][0] == 0.0 and s["t_s"][-1] == pytest.approx(1.5)
    assert np.isnan(s["p1_pa"][s["gap"] > 0]).all() and s["gap"].sum() > 40


def test_export_import_round_trip_in_python(tmp_path):
    from pamtwin.run.loop import run_scenario
    from pamtwin.run.scenario import load_scenario
    src = tmp_path / "twin.mcap"
    run_scenario(load_scenario("open-loop-chirp", duration_s=0.5), src, progress=False)
    csv = export_csv(src, tmp_path / "twin.csv")
    back = import_csv(csv, None, None, tmp_path / "back.mcap")
    a, b = read_log(src).signals, read_log(tmp_path / "back.mcap").signals
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    assert back.info["regular"] and not back.info["resampled"]


@pytest.mark.parametrize("text,args,needle", [
    ("t,a\n0,1\n0.002,2\n0.001,3\n", ["--map", "t=t_s", "--map", "a=angle_rad"],
     "row 4, column 't': time 0.001 is not after the previous row's 0.002"),
    ("t,a\n0,1\n0.001,abc\n", ["--map", "t=t_s,a=angle_rad"], "row 3, column 'a': 'abc' is not a number"),
    ("t,a\n0,1\n0.001,2\n", ["--map", "t=t_s"], "needs an angle column"),
    ("t,a\n0,1\n0.001,2\n", ["--map", "a=angle_rad"], "no time column"),
    ("t,a\n0,1\n0.001,2\n", ["--map", "t=t_s", "--map", "a=angle_rad", "--units", "a=furlong"],
     "unknown unit 'furlong' for angle_rad"),
    ("t,a\n0,1\n0.001,2\n", ["--map", "t=t_s", "--map", "b=angle_rad"], "no column 'b'"),
    ("t,a\n0,1\n0.001,2\n", ["--map", "t=t_s", "--map", "a=angel_rad"], "unknown field 'angel_rad'"),
    ("t,a\n0,1\n0.001\n", ["--map", "t=t_s", "--map", "a=angle_rad"], "row 3 has 1 cells"),
    ("t,a\n0,1\n,2\n", ["--map", "t=t_s", "--map", "a=angle_rad"], "row 3, column 't': time '' is missing"),
])
def test_bad_inputs_one_line_exit_2(cli, tmp_path, text, args, needle):
    p = _write(tmp_path, text)
    out = tmp_path / "o.mcap"
    line = _one_line_error(cli("import", p, *args, "-o", out))
    assert needle in line, line
    assert not out.exists()


def test_cli_import_export_round_trip_fit_999(cli, tmp_path):
    """(a) twin log -> CSV -> import -> compare: NRMSE fit >= 99.9 % on every signal."""
    import json
    x = tmp_path / "x.mcap"
    assert cli("run", "open-loop-chirp", "--duration", "3", "-o", x).returncode == 0
    assert cli("export", x, "-o", tmp_path / "x.csv").returncode == 0
    proc = cli("import", tmp_path / "x.csv", "-o", tmp_path / "y.mcap")
    assert proc.returncode == 0, proc.stderr
    proc = cli("compare", x, tmp_path / "y.mcap", "--json", "--tolerance", "all=fit>99.9")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    res = json.loads(proc.stdout)
    assert {"angle", "velocity", "p1", "p2", "u1", "u2", "f1", "f2"} <= set(res["signals"])
    assert all(s["fit_pct"] >= 99.9 for s in res["signals"].values()), res["signals"]
    assert res["b"]["source"] == "hardware" and res["pass"]


def test_export_names_the_fields_it_cannot_write(tmp_path, capsys):
    """A log with a string field exports its numbers and says which field it left out."""
    from pamtwin.cli import main
    from pamtwin.log import SAMPLE_FIELDS, RunLogWriter
    path = tmp_path / "s.mcap"
    w = RunLogWriter(path, {"name": "s"}, {})
    for k in range(4):
        w.write_sample({**{f: 0.0 for f in SAMPLE_FIELDS}, "t_s": k * 1e-3, "note": "hello"})
    w.close()
    assert read_log(path).skipped_fields == ("note",)
    assert main(["export", str(path), "-o", str(tmp_path / "s.csv")]) == 0
    err = capsys.readouterr().err
    assert "note" in err and "not numbers" in err
    assert "note" not in (tmp_path / "s.csv").read_text().splitlines()[0]
