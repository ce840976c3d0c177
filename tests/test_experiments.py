"""The paper's Section IV experiments on the ideal twin: metrics from the logs against its documented bands.

Each band is the one `docs/experiments.md` states for the ideal profile
(`--profile ideal`: the paper's target where the ideal twin meets it, its own
documented band where it does not); the bench profile's scoreboard is
tests/test_claims.py's.  Every scenario is run once, to an MCAP log, and
measured from the log.
"""
import math

import numpy as np
import pytest

from pamtwin.log import read_log
from pamtwin.params import PROFILES
from pamtwin.analysis.metrics import log_metrics
from pamtwin.run.loop import run_scenario
from pamtwin.run.scenario import bundled, load_scenario

#: The ideal twin's bands were measured with the settings of conftest.ideal_as_measured (its settings then).
EXPERIMENTS = ["square-4bar", "square-2bar", "square-no-load", "sine-2s", "wide-25deg-arm", "tube-10m",
               "mass-1kg", "mass-5kg"]


@pytest.fixture(scope="module")
def logs(tmp_path_factory, ideal_as_measured):
    out = {}
    d = tmp_path_factory.mktemp("experiments")
    for name in EXPERIMENTS:
        path = d / f"{name}.mcap"
        run_scenario(load_scenario(name, ideal_as_measured(name)), path, params=str(PROFILES["ideal"]), progress=False)
        out[name] = read_log(path)
    return out


def _metrics(logs, name):
    return log_metrics(logs[name])


def test_all_experiments_are_bundled_and_complete(logs):
    assert set(EXPERIMENTS) <= set(bundled())
    for name, log in logs.items():
        assert log.status == "complete", name
        assert np.all(np.abs(log.signals["angle_rad"]) < math.radians(40)), f"{name} hit the stops"


def test_table1_4bar_within_25_percent_of_paper(logs):
    m = _metrics(logs, "square-4bar")
    assert len(m["steps"]) == 2
    assert m["rise_time_s"] == pytest.approx(0.112, rel=0.25)
    assert m["settling_time_s"] == pytest.approx(0.119, rel=0.25)
    assert m["steady_state_error_deg"] < 0.05
    # not met: the paper's 1.9 % overshoot; the twin's documented band is 3-6 %
    assert 3.0 <= m["positive_overshoot_pct"] <= 6.0


def test_table1_2bar_and_the_pressure_finding(logs):
    m4, m2 = _metrics(logs, "square-4bar"), _metrics(logs, "square-2bar")
    assert m2["steady_state_error_deg"] < 0.05
    # the paper's finding: pm = 4 bar settles faster and overshoots less than pm = 2 bar
    assert m4["settling_time_s"] < m2["settling_time_s"]
    assert m4["positive_overshoot_pct"] < m2["positive_overshoot_pct"]
    assert m4["negative_overshoot_pct"] < m2["negative_overshoot_pct"]
    # documented shortfall: the 2 bar rise is ~0.12 s, not the paper's 0.075 s
    assert 0.09 <= m2["rise_time_s"] <= 0.15


def test_wide_range_with_arm_under_paper_max_error(logs):
    m = _tracking(logs, "wide-25deg-arm")
    assert np.ptp(np.degrees(logs["wide-25deg-arm"].signals["angle_rad"])) > 45
    assert m["max_error_deg"] < 3.25


def _tracking(logs, name):
    """Metrics of a sine scenario after the start-up from rest, as the report computes them."""
    from pamtwin.analysis.metrics import MetricSettings
    from pamtwin.analysis.report import TRACKING_START_S
    return log_metrics(logs[name], MetricSettings(t_start_s=TRACKING_START_S))


def test_tube_degrades_tracking_but_stays_stable(logs, ideal_as_measured):
    ref = logs["tube-10m"]
    assert ref.json_meta("params")["line"]["tube_length_m"] == 10.0
    tube = _tracking(logs, "tube-10m")
    assert tube["max_error_deg"] < 1.0          # the paper: "always less than 1 deg"
    # the paper's finding: the tube degrades tracking (same run without it)
    from pamtwin.analysis.metrics import MetricSettings, compute
    from pamtwin.analysis.report import TRACKING_START_S
    rows = []
    run_scenario(load_scenario("tube-10m", ["params.line.tube_length_m=0", *ideal_as_measured("tube-10m")]), None, params=str(PROFILES["ideal"]),
                 progress=False,
                 on_sample=rows.append)
    free = compute([r["t_s"] for r in rows], np.degrees([r["angle_ref_rad"] for r in rows]),
                   np.degrees([r["angle_rad"] for r in rows]), MetricSettings(t_start_s=TRACKING_START_S))
    assert tube["rms_error_deg"] > 1.5 * free["rms_error_deg"]
    e = np.abs(np.degrees(ref.signals["angle_ref_rad"] - ref.signals["angle_rad"]))
    t = ref.signals["t_s"]
    assert e[t > t[-1] - 2].max() < 1.0         # no growing oscillation at the end


@pytest.mark.parametrize("name,after_max,last_max", [("mass-1kg", 3.0, 0.1), ("mass-5kg", 10.0, 0.2)])
def test_mass_steps_are_rejected(logs, name, after_max, last_max):
    log = logs[name]
    t, e = log.signals["t_s"], np.abs(np.degrees(log.signals["angle_ref_rad"] - log.signals["angle_rad"]))
    assert log.signals["payload_kg"][t < 10].max() == 0.0 and log.signals["payload_kg"][-1] > 0
    assert e[(t > 2) & (t < 10)].max() < 0.1
    assert e[t >= 10].max() < after_max
    assert e[t >= t[-1] - 4].max() < last_max


def test_no_arm_scenarios(logs):
    """Figs. 7 and 9, the arm off the pulley: the rise time and the sine tracking match the
    paper; the settling time does not (documented band)."""
    sq = _metrics(logs, "square-no-load")
    assert sq["rise_time_s"] == pytest.approx(0.113, rel=0.25)
    assert sq["steady_state_error_deg"] < 0.1
    assert 0.3 <= sq["settling_time_s"] <= 0.6          # not met: the paper's 0.148 s
    sine = _tracking(logs, "sine-2s")
    assert sine["max_error_tracking_deg"] < 1.0         # the paper: "less than 1 deg" in tracking
    assert sine["max_error_switching_deg"] < 2.24       # the paper's switching error
