"""Outputs never destroy an input or an existing file unless complete."""
import os
import stat

import pytest

from pamtwin.outputs import OutputError, atomic_output, check_output, write_text


def test_check_output_refuses_bad_places(tmp_path):
    (tmp_path / "f.txt").write_text("x")
    (tmp_path / "d").mkdir()
    cases = {
        str(tmp_path / "nodir" / "x.mcap"): "does not exist",
        str(tmp_path / "f.txt" / "x.mcap"): "is a file, not a folder",
        str(tmp_path / "d"): "is a folder",
    }
    for path, words in cases.items():
        with pytest.raises(OutputError, match=words):
            check_output(path)
    with pytest.raises(OutputError, match="is an input"):
        check_output(tmp_path / "f.txt", inputs=[tmp_path / "f.txt"])
    with pytest.raises(OutputError, match="is an input"):       # the same file by another name
        check_output(tmp_path / "d" / ".." / "f.txt", inputs=[str(tmp_path / "f.txt")])
    with pytest.raises(OutputError, match="is a file; an output folder"):
        check_output(tmp_path / "f.txt", folder=True)
    assert check_output(tmp_path / "new.mcap", inputs=[tmp_path / "f.txt"]) == tmp_path / "new.mcap"
    assert check_output(tmp_path / "d", folder=True) == tmp_path / "d"


def test_atomic_output_replaces_only_when_complete(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_output(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert sorted(os.listdir(tmp_path)) == ["out.csv"]            # no temporary left behind
    with atomic_output(target) as tmp:
        tmp.write_text("new")
        assert target.read_text() == "old"                        # untouched until complete
    assert target.read_text() == "new"
    assert stat.S_IMODE(target.stat().st_mode) & 0o044            # readable by others, as a plain file


def test_atomic_output_keeps_a_finalized_log_on_error(tmp_path):
    target = tmp_path / "run.mcap"
    with pytest.raises(KeyboardInterrupt):
        with atomic_output(target, keep_on_error=True) as tmp:
            tmp.write_bytes(b"finalized up to the fault")
            raise KeyboardInterrupt
    assert target.read_bytes() == b"finalized up to the fault"


def test_write_text(tmp_path):
    assert write_text(tmp_path / "a.yaml", "k: 1\n").read_text() == "k: 1\n"
