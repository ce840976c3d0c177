"""Prescribed signals of open-loop scenarios: each against its definition."""
import math

import numpy as np
import pytest

from pamtwin import ScenarioError
from pamtwin.run.signals import build_signal


def test_steps_ramp_chirp_sine_square():
    st = build_signal({"type": "steps", "times_s": [0, 1, 2], "values": [5, 6, 4]}, "s")
    assert [st(t) for t in (0.0, 0.999, 1.0, 1.5, 2.0, 9.0)] == [5, 5, 6, 6, 4, 4]
    rp = build_signal({"type": "ramp", "t0_s": 1, "t1_s": 3, "v0": 2, "v1": 6}, "r")
    assert [rp(t) for t in (0, 1, 2, 3, 4)] == [2, 2, 4, 6, 6]
    ch = build_signal({"type": "chirp", "offset": 5, "amplitude": 1, "f0_hz": 1, "f1_hz": 3, "t1_s": 2}, "c")
    # instantaneous frequency f0 + (f1 - f0) t / T: zero crossings get closer
    t = np.arange(0, 2, 1e-4)
    y = np.array([ch(x) for x in t]) - 5
    zc = t[1:][np.diff(np.sign(y)) != 0]
    assert np.diff(zc)[-1] < 0.5 * np.diff(zc)[0]
    assert ch(2.5) == 5.0
    sn = build_signal({"type": "sine", "offset": 0, "amplitude": 10, "period_s": 2}, "x")
    assert sn(0.5) == pytest.approx(10) and sn(1.5) == pytest.approx(-10)
    sq = build_signal({"type": "square", "offset": 0, "amplitude": 10, "period_s": 2, "t0_s": 1}, "q")
    assert [sq(t) for t in (0.5, 1.0, 1.9, 2.0, 3.0)] == [0, 10, 10, -10, 10]


def test_table_from_csv_interpolates(tmp_path):
    f = tmp_path / "u.csv"
    f.write_text("t_s,u1_v\n0,5\n1,7\n2,3\n")
    tb = build_signal({"type": "table", "path": "u.csv", "value_column": "u1_v"}, "v", tmp_path)
    assert [tb(t) for t in (0, 0.5, 1.5, 5)] == [5, 6, 5, 3]
    f.write_text("t_s,u1_v\n0,5\n1,x\n")
    with pytest.raises(ScenarioError, match="u.csv row 3: non-numeric"):
        build_signal({"type": "table", "path": "u.csv", "value_column": "u1_v"}, "v", tmp_path)
    with pytest.raises(ScenarioError, match="column 'u9' not in u.csv"):
        build_signal({"type": "table", "path": "u.csv", "value_column": "u9"}, "v", tmp_path)


@pytest.mark.parametrize("spec,match", [
    ({"type": "stepz"}, r"v.type = 'stepz': must be one of"),
    ({"type": "ramp", "t0_s": 1, "t1_s": 0, "v0": 0, "v1": 1}, r"v.t1_s = 0.0: must be > t0_s"),
    ({"type": "sine", "offset": 0, "amplitude": 1}, r"v.period_s: required key"),
    ({"type": "constant", "value": math.nan}, r"v.value = nan: must be finite"),
    ({"type": "constant", "value": 1, "extra": 2}, r"v.extra: unknown key"),
    ({"type": "chirp", "offset": 5, "amplitude": 1, "f0_hz": 0, "f1_hz": 3, "t1_s": 2}, r"v.f0_hz = 0: must be > 0"),
    ({"type": "steps", "times_s": [0, "a"], "values": [1, 2]}, r"v.times_s\[1\] = 'a': must be a number"),
    ({"type": "steps", "times_s": [0, 1], "values": [1]}, r"v: times_s and values must be lists of equal"),
    ({"type": "steps", "times_s": [0, 0], "values": [1, 2]}, r"v.times_s = \[0.0, 0.0\]: must be strictly increasing"),
    ({"type": "mirror", "of": True}, r"v.of = True: must be an integer"),
    ({"type": "table", "path": "none.csv", "value_column": "u"}, r"v.path = 'none.csv': file not found"),
])
def test_bad_signals(spec, match):
    with pytest.raises(ScenarioError, match=match) as ei:
        build_signal(spec, "v")
    assert "\n" not in str(ei.value)


def test_defaults_and_mirror_marker():
    sq = build_signal({"type": "square", "offset": 1, "amplitude": 2, "period_s": 1}, "q")
    assert [sq(t) for t in (0.0, 0.6)] == [3, -1]                      # t0_s defaults to 0
    sn = build_signal({"type": "sine", "offset": 0, "amplitude": 1, "period_s": 4, "phase_deg": 90}, "s")
    assert sn(0.0) == pytest.approx(1.0, abs=1e-15)                     # 90 deg = quarter period
    assert build_signal({"type": "mirror", "of": 0}, "m") == ("mirror", 0, 5.0)
    assert build_signal(6, "c")(3.0) == 6.0
