"""Command-line conventions: --version, --help, --json everywhere, -q, one exit-status table, one error boundary."""
from __future__ import annotations

import importlib
import json

import pytest

from pamtwin import __version__
from pamtwin.cli import build_parser, main

SMALL = """name: small
kind: open-loop
duration_s: 0.2
valves: [{type: constant, value: 5.5}, {type: mirror, of: 0}]
"""


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"pamtwin {__version__}"


def test_every_help_exits_0(capsys):
    sub = next(a for a in build_parser()._actions if a.dest == "cmd")   # the subcommands, as argparse holds them
    assert {"run", "scenarios", "bench", "synth", "replay", "fit", "compare", "export", "import", "metrics",
            "report", "render", "sweep"} <= set(sub.choices)
    for name in sub.choices:
        with pytest.raises(SystemExit) as e:
            main([name, "--help"])
        assert e.value.code == 0, name
    capsys.readouterr()


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    (d / "small.yaml").write_text(SMALL)
    assert main(["run", str(d / "small.yaml"), "-o", str(d / "a.mcap"), "-q"]) == 0
    (d / "rec.csv").write_text("time,theta\n" + "".join(f"{0.01 * k:.2f},{0.001 * k:.4f}\n" for k in range(30)))
    return d


def json_of(capsys, argv) -> object:
    capsys.readouterr()
    rc = main(argv)
    out = capsys.readouterr().out
    assert rc in (0, 1), (argv, rc)
    return json.loads(out)


def test_every_json_output_parses(files, capsys):
    d = str(files)
    cases = [
        ["run", f"{d}/small.yaml", "-o", f"{d}/j.mcap", "-q", "--json"],
        ["scenarios", "--json"],
        ["metrics", f"{d}/a.mcap", "--json"],
        ["export", f"{d}/a.mcap", "-o", f"{d}/a.csv", "--json"],
        ["compare", f"{d}/a.mcap", f"{d}/j.mcap", "--json"],
        ["replay", f"{d}/a.mcap", "--mode", "open", "-o", f"{d}/r.mcap", "-q", "--json"],
        ["import", f"{d}/rec.csv", "--map", "time=t_s,theta=angle_rad", "-o", f"{d}/i.mcap", "--json"],
        ["synth", "--json", "--horizon", "150"],
        ["report", "-o", f"{d}/rep", "--only", "square-no-load", "-q", "--json"],
    ]
    for argv in cases:
        doc = json_of(capsys, argv)
        assert doc, argv
    assert json_of(capsys, ["scenarios", "--json"])[0].keys() >= {"name", "kind", "duration_s"}


def test_unexpected_errors_are_one_line_and_debug_shows_them(monkeypatch, capsys):
    cli_main = importlib.import_module("pamtwin.cli.main")   # pamtwin.cli.main is also the function

    def boom(args):
        raise TypeError("complex vs float")

    monkeypatch.setattr(cli_main, "_cmd_scenarios", boom)
    assert main(["scenarios"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unexpected TypeError: complex vs float" in err and "--debug" in err
    with pytest.raises(TypeError):
        main(["--debug", "scenarios"])


def test_os_errors_are_one_line(monkeypatch, capsys):
    cli_main = importlib.import_module("pamtwin.cli.main")   # pamtwin.cli.main is also the function

    def full(args):
        raise OSError(28, "No space left on device", "/data/x.mcap")

    monkeypatch.setattr(cli_main, "_cmd_scenarios", full)
    assert main(["scenarios"]) == 2
    assert capsys.readouterr().err == "pamtwin: error: /data/x.mcap: No space left on device\n"


@pytest.mark.parametrize("content, words", [
    (b"name: \xff\xfe bad\n", "not a UTF-8 text file"),
    (b"\x89MCAP0\r\n\x01\x02", "is an MCAP log"),
    (b"name: a\x00b\n", "a binary file"),
])
def test_yaml_inputs_that_are_not_text(tmp_path, capsys, content, words):
    f = tmp_path / "s.yaml"
    f.write_bytes(content)
    for argv in (["run", str(f), "-o", str(tmp_path / "x.mcap")], ["run", "--params", str(f), "-o", str(tmp_path / "y.mcap")],
                 ["sweep", str(f), "-o", str(tmp_path / "sw")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and words in err, (argv, err)
