"""The fields each replay and fit mode needs: one table, the checks, the messages and the --help agree.

A mode refused names what it needs, what the recording lacks and the modes
the recording does allow; each mode it suggests must then be accepted.
"""
import numpy as np
import pytest

from pamtwin.analysis.fit import FitError, fit_log
from pamtwin.analysis.modes import FIT_MODES, MODES, NEEDS
from pamtwin.analysis.replay import ReplayError, prepare
from pamtwin.log import read_log, write_log

N = 200


def recording(tmp_path, fields):
    t = np.arange(N) * 1e-3
    full = {"angle_rad": 0.1 * np.sin(t), "angle_ref_rad": np.full(N, 0.1), "p1_pa": np.full(N, 4e5),
            "p2_pa": np.full(N, 4.2e5), "u1_v": np.full(N, 5.2), "u2_v": np.full(N, 4.8)}
    sig = {"t_s": t, **{k: full[k] for k in fields}}
    return read_log(write_log(tmp_path / "rec.mcap", sig, {"name": "rec", "kind": "hardware"}, {}, "hardware"))


@pytest.mark.parametrize("fields", [("angle_rad",), ("angle_rad", "p1_pa", "p2_pa"),
                                    ("p1_pa", "p2_pa", "u1_v", "u2_v"), ("angle_rad", "angle_ref_rad", "u1_v", "u2_v")])
def test_a_refused_mode_names_its_fields_and_every_mode_it_suggests_is_accepted(fields, tmp_path):
    log = recording(tmp_path, fields)
    for mode in MODES:
        lacking = [f for f in NEEDS[mode] if f not in fields]
        # the contract fills a missing reference with the measured angle: closed mode has one wherever the angle is
        if "angle_rad" in fields:
            lacking = [f for f in lacking if f != "angle_ref_rad"]
        if not lacking:
            prepare(log, mode)
            continue
        with pytest.raises(ReplayError) as err:
            prepare(log, mode)
        msg = str(err.value)
        assert f"--mode {mode} needs {', '.join(NEEDS[mode])}" in msg and "\n" not in msg
        assert f"lacks {', '.join(lacking)} (" in msg
        if "it has what --mode" in msg:
            for other in msg.split("it has what --mode ")[1].split(" needs")[0].split(" or "):
                prepare(log, other)
        else:
            assert "no closed/open/pressure mode fits it" in msg
            for other in MODES:
                with pytest.raises(ReplayError):
                    prepare(log, other)


def test_time_and_angle_only_cannot_be_fitted_and_the_fit_says_why(tmp_path):
    log = recording(tmp_path, ("angle_rad",))
    with pytest.raises(FitError, match=r"--mode pressure needs p1_pa, p2_pa; the recording lacks p1_pa, p2_pa "
                                       r"\(the pressures\): no open/pressure mode fits it"):
        fit_log(log, "friction")


def test_the_help_of_replay_and_fit_lists_the_fields_of_each_mode(cli):
    r = cli("replay", "--help")
    text = " ".join(r.stdout.split())
    for mode in MODES:
        assert f"{mode}: " in text and ", ".join(NEEDS[mode]) in text
    text = " ".join(cli("fit", "--help").stdout.split())
    for mode in FIT_MODES:
        assert ", ".join(NEEDS[mode]) in text
