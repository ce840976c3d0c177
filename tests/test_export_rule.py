"""``pamtwin export -o FILE`` follows ``run``'s rule for existing files: it replaces only a CSV it could have
written (first line a ``t_s,...`` header of field names), and only by a complete file written beside it."""
import numpy as np
import pytest

from pamtwin.log import write_log
from pamtwin.log.csvio import export_csv, import_csv
from pamtwin.outputs import OutputError, check_csv_output, is_export_csv


@pytest.fixture
def log(tmp_path):
    n = 50
    t = np.arange(n) * 1e-3
    path = tmp_path / "run.mcap"
    write_log(path, {"t_s": t, "angle_rad": np.sin(t), "p1_pa": np.full(n, 3e5), "p2_pa": np.full(n, 2e5)},
              {"name": "t"}, {}, source="hardware")
    return path


def _one_line_error(proc):
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


@pytest.mark.parametrize("name,text", [("notes.txt", "my notes\n"), ("rec.csv", "time,theta\n0,1\n0.001,2\n"),
                                       ("quoted.csv", '"t_s","angle_rad"\n0,1\n'), ("run.yaml", "name: x\n")])
def test_export_refuses_to_replace_a_file_it_could_not_have_written(cli, log, tmp_path, name, text):
    target = tmp_path / name
    target.write_text(text)
    line = _one_line_error(cli("export", log, "-o", target))
    assert f"-o {target}" in line and "not a CSV export" in line
    assert target.read_text() == text
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["run.mcap", name])   # nothing left beside it


def test_export_replaces_its_own_export_and_an_empty_file(cli, log, tmp_path):
    target = tmp_path / "run.csv"
    target.write_text("t_s,angle_rad\n0,0\n")          # an older export (fewer fields)
    proc = cli("export", log, "-o", target)
    assert proc.returncode == 0, proc.stderr
    assert is_export_csv(target) and len(target.read_text().splitlines()) == 51
    again = cli("export", log, "-o", target)          # and again: an export replaces an export
    assert again.returncode == 0, again.stderr
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    assert cli("export", log, "-o", empty).returncode == 0
    back = import_csv(target)
    assert back.info["samples"] == 50


def test_the_python_export_follows_the_rule_too(log, tmp_path):
    notes = tmp_path / "notes.txt"
    notes.write_text("keep me\n")
    with pytest.raises(OutputError, match="not a CSV export"):
        export_csv(log, notes)
    assert notes.read_text() == "keep me\n"
    assert check_csv_output(tmp_path / "new.csv") == tmp_path / "new.csv"


def test_an_export_that_fails_midway_leaves_the_old_file_whole(log, tmp_path, monkeypatch):
    target = tmp_path / "run.csv"
    export_csv(log, target)
    before = target.read_bytes()

    def broken(fname, *a, **kw):
        with open(fname, "w") as f:
            f.write("t_s,angle_rad\n0,")      # half a file, then the disk is full
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(np, "savetxt", broken)
    from pamtwin.outputs import OutputError
    with pytest.raises(OutputError, match="No space left on device; the partial file was removed"):
        export_csv(log, target)
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.mcap"]


def test_is_export_csv():
    import pathlib
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        p = pathlib.Path(d) / "x.csv"
        for text, ok in [("t_s,angle_rad\n", True), ("\ufefft_s,angle_rad,p1_pa\r\n1,2,3\r\n", True),
                         ("t_s\n", False), ("time,angle\n", False), ('"t_s","angle_rad"\n', False),
                         ("t_s,angle rad\n", False), ("", False)]:
            p.write_text(text, encoding="utf-8")
            assert is_export_csv(p) == ok, text
        p.write_bytes(b"\x89MCAP0\r\n")
        assert not is_export_csv(p)
