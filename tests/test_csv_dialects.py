"""CSV recordings read with the standard library's ``csv``: quoted cells and headers, a BOM, CRLF, semicolons,
tabs and white space, and ``--map`` naming any column (a comma or an ``=`` in its name)."""
import csv
import math

import numpy as np
import pytest

from pamtwin.log import read_log
from pamtwin.log.csvio import HardwareImportError, import_csv, parse_pairs, read_table, sniff_delimiter, split_pairs

ATM = 101325.0
BAR = 1e5
ROWS = [(0.001 * k, 0.01 * k, 2e5 + 100.0 * k) for k in range(20)]


def _write_csv(path, header, rows=ROWS, encoding="utf-8", **fmt):
    with open(path, "w", newline="", encoding=encoding) as f:
        w = csv.writer(f, **fmt)
        w.writerow(header)
        w.writerows(rows)
    return path


def _one_line_error(proc):
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


def _check_signals(s):
    assert np.allclose(s["t_s"], [r[0] for r in ROWS])
    assert np.allclose(s["angle_rad"], [r[1] for r in ROWS])
    assert np.allclose(s["p1_pa"], [r[2] for r in ROWS])


def test_a_quoted_header_written_by_csv_writer_imports(cli, tmp_path):
    """``csv.writer(quoting=QUOTE_NONNUMERIC)``: ``"t_s","angle_rad","p1_pa"`` then unquoted numbers."""
    src = _write_csv(tmp_path / "quoted.csv", ["t_s", "angle_rad", "p1_pa"], quoting=csv.QUOTE_NONNUMERIC)
    assert src.read_text().splitlines()[0] == '"t_s","angle_rad","p1_pa"'
    out = tmp_path / "quoted.mcap"
    proc = cli("import", src, "-o", out)
    assert proc.returncode == 0, proc.stderr
    log = read_log(out)
    assert log.source == "hardware" and log.status == "complete" and len(log) == len(ROWS)
    _check_signals(log.signals)


@pytest.mark.parametrize("fmt", [
    dict(quoting=csv.QUOTE_NONNUMERIC), dict(quoting=csv.QUOTE_ALL), dict(quoting=csv.QUOTE_MINIMAL),
    dict(delimiter=";"), dict(delimiter=";", quoting=csv.QUOTE_ALL), dict(delimiter="\t"),
    dict(lineterminator="\r\n"), dict(lineterminator="\n"), dict(lineterminator="\r"),
], ids=["nonnumeric", "all", "minimal", "semicolon", "semicolon-quoted", "tab", "crlf", "lf", "cr"])
def test_dialects_written_by_csv_writer_read_back(tmp_path, fmt):
    src = _write_csv(tmp_path / "r.csv", ["t_s", "angle_rad", "p1_pa"], **fmt)
    tab = read_table(src)
    assert tab.has_header and tab.names == ["t_s", "angle_rad", "p1_pa"]
    assert tab.delimiter == fmt.get("delimiter", ",")
    assert len(tab.rows) == len(ROWS)
    _check_signals(import_csv(src).signals)


def test_a_utf8_bom_and_crlf(tmp_path):
    src = _write_csv(tmp_path / "excel.csv", ["t_s", "angle_rad", "p1_pa"], encoding="utf-8-sig", lineterminator="\r\n")
    assert src.read_bytes()[:3] == b"\xef\xbb\xbf" and b"\r\n" in src.read_bytes()
    tab = read_table(src)
    assert tab.names[0] == "t_s"                       # not "\ufefft_s"
    assert tab.line_no[:2] == [2, 3]                   # CRLF counted as one line end
    _check_signals(import_csv(src).signals)


def test_semicolons_with_a_header_and_gauge_units(cli, tmp_path):
    src = tmp_path / "semi.csv"
    src.write_bytes(("Zeit [ms];Winkel [deg];Druck 1 [bar]\r\n"
                     + "".join(f"{k};{0.5 * k};{2.0 + 0.01 * k}\r\n" for k in range(30))).encode())
    out = tmp_path / "semi.mcap"
    proc = cli("import", src, "--map", "Zeit [ms]=t_s,Winkel [deg]=angle_rad,Druck 1 [bar]=p1_pa",
               "--units", "Zeit [ms]=ms", "--units", "Winkel [deg]=deg", "--units", "Druck 1 [bar]=bar", "-o", out)
    assert proc.returncode == 0, proc.stderr
    s = read_log(out).signals
    assert s["t_s"][1] == pytest.approx(1e-3) and s["angle_rad"][2] == pytest.approx(math.radians(1.0))
    assert s["p1_pa"][0] == pytest.approx(2e5 + ATM)


def test_a_column_whose_name_holds_a_comma_or_an_equals_sign_mapped_with_map(cli, tmp_path):
    header = ["time", "Druck, Kammer 1 [bar]", "theta=x/r", 'say "hi"']
    rows = [(0.001 * k, 2.0 + 0.01 * k, 0.02 * k, 1.0) for k in range(20)]
    src = _write_csv(tmp_path / "comma.csv", header, rows)
    assert src.read_text().splitlines()[0] == 'time,"Druck, Kammer 1 [bar]",theta=x/r,"say ""hi"""'
    out = tmp_path / "comma.mcap"
    proc = cli("import", src, "--map", 'time=t_s,"Druck, Kammer 1 [bar]"=p1_pa', "--map", "theta=x/r=-angle_rad",
               "--units", '"Druck, Kammer 1 [bar]"=bar', "-o", out, "--json")
    assert proc.returncode == 0, proc.stderr
    s = read_log(out).signals
    assert np.allclose(s["p1_pa"], [BAR * r[1] + ATM for r in rows])
    assert np.allclose(s["angle_rad"], [-r[2] for r in rows])
    # unquoted, the comma splits the pairs: one line naming the value and the quoting that works
    proc = cli("import", src, "--map", "time=t_s,Druck, Kammer 1 [bar]=p1_pa", "-o", tmp_path / "x.mcap")
    line = _one_line_error(proc)
    assert "--map" in line and "'Druck' is not COLUMN=FIELD" in line and '\'"Druck, Kammer 1 [bar]"=p1_pa\'' in line
    assert not (tmp_path / "x.mcap").exists()
    # the error that lists the columns shows them as --map takes them
    proc = cli("import", src, "--map", "time=t_s,nope=p1_pa", "-o", tmp_path / "x.mcap")
    assert '"Druck, Kammer 1 [bar]"' in _one_line_error(proc)


def test_a_quoted_name_with_a_doubled_quote_in_python(tmp_path):
    src = _write_csv(tmp_path / "q.csv", ["t", 'say "hi"'], [(0.001 * k, 0.1 * k) for k in range(10)])
    res = import_csv(src, parse_pairs(['t=t_s,"say ""hi"""=angle_rad'], "--map"))
    assert res.signals["angle_rad"][3] == pytest.approx(0.3)


def test_white_space_separated_aligned_columns_comments_and_blank_lines(tmp_path):
    src = tmp_path / "ws.txt"
    src.write_text("# logger v2\n\n   t_s     angle_rad    p1_pa\n"
                   + "".join(f"  {r[0]:.3f}\t {r[1]:10.4f}   {r[2]:.1f}  \n" for r in ROWS[:10])
                   + "# a comment between rows\n"
                   + "".join(f"{r[0]:.3f} {r[1]:.4f} {r[2]:.1f}\n" for r in ROWS[10:]) + "\n\n")
    tab = read_table(src)
    assert tab.delimiter == " " and tab.names == ["t_s", "angle_rad", "p1_pa"]
    assert tab.line_no[0] == 4 and tab.line_no[10] == 15   # the file's own line numbers, comments counted
    _check_signals(import_csv(src).signals)


def test_headerless_numbered_columns_and_empty_cells(tmp_path):
    src = tmp_path / "n.csv"
    src.write_text("".join(f"{r[0]},{'' if k == 5 else r[1]},{r[2]}\n" for k, r in enumerate(ROWS)))
    tab = read_table(src)
    assert not tab.has_header and tab.names == ["1", "2", "3"]
    res = import_csv(src, {"1": "t_s", "2": "angle_rad", "3": "p1_pa"})
    assert res.info["missing_cells"] == {"angle_rad": 1}
    _check_signals(res.signals)          # the missing cell is interpolated, on the line


@pytest.mark.parametrize("lines,delim", [
    (["a,b,c\n", "1,2,3\n"], ","), (["a;b;c\n", "1,5;2,5;3\n"], ";"), (["a\tb c\td\n", "1\t2\t3\n"], "\t"),
    (['"a, x","b"\n', "1,2\n"], ","), (["a  b   c\n", " 1 2 3\n"], " "), (['"a";"b,c"\n', "1;2\n"], ";"),
])
def test_sniffed_delimiter(lines, delim):
    assert sniff_delimiter(lines) == delim


def test_split_pairs_and_its_one_line_errors():
    assert split_pairs('t=t_s, "p, bar"=p1_pa,a=b=angle_rad', "--map") == [
        ("t", "t_s"), ("p, bar", "p1_pa"), ("a=b", "angle_rad")]
    assert split_pairs(' "x"  =  -p1_pa ', "--map") == [("x", "-p1_pa")]
    for text, needle in [("angle", "'angle' is not COLUMN=FIELD"), ('"abc=x', "is not closed"),
                         ('"a"b=x', 'quoted column "a" must be followed by =VALUE'), ("a=", "no value after 'a'="),
                         ('"a"=b=c', "is not one value")]:
        with pytest.raises(HardwareImportError) as e:
            split_pairs(text, "--map")
        assert needle in str(e.value) and "\n" not in str(e.value), (text, e.value)


def test_a_bad_map_value_is_one_line_on_the_command_line(cli, tmp_path):
    src = _write_csv(tmp_path / "r.csv", ["t_s", "angle_rad"], [(0.001 * k, 0.0) for k in range(5)])
    line = _one_line_error(cli("import", src, "--map", '"t_s=t_s', "-o", tmp_path / "r.mcap"))
    assert line.startswith("pamtwin: error: --map") and "not closed" in line
