"""The paper's claims as checks: how each is read and judged, the cost, the parameter-file edits of calibration."""
import math

import pytest

from pamtwin.analysis import claims
from pamtwin.config import load_yaml
from pamtwin.errors import ParameterError
from pamtwin.params import PROFILES, load_params


def _metrics(**over):
    """Metrics of the claims' scenarios at the paper's own numbers (every claim holds)."""
    m = {
        "square-no-load": {"rise_time_s": 0.112, "settling_time_s": 0.119, "positive_overshoot_pct": 1.9,
                           "negative_overshoot_pct": 21.45, "steady_state_error_deg": 0.021},
        "square-no-load-2bar": {"rise_time_s": 0.075, "settling_time_s": 0.418, "positive_overshoot_pct": 10.65,
                                "negative_overshoot_pct": 23.8, "steady_state_error_deg": 0.04},
        "sine-2s": {"max_error_switching_deg": 2.24, "max_error_tracking_deg": 0.9},
        "wide-25deg-arm": {"max_error_deg": 3.25},
        "tube-10m": {"max_error_deg": 0.5},
        "mass-1kg": {"max_error_last_4s_deg": 0.05},
        "mass-5kg": {"max_error_last_4s_deg": 0.1},
    }
    for key, value in over.items():
        sc, k = key.split(":")
        m[sc][k] = value
    return m


def test_the_papers_own_numbers_hold_every_claim():
    scores = claims.score(_metrics())
    assert [s.number for s in scores] == list(range(1, 15))
    assert all(s.holds for s in scores), [s for s in scores if not s.holds]
    assert claims.cost(scores) == pytest.approx(sum(s.residual ** 2 for s in scores))


@pytest.mark.parametrize("key,value,number", [
    ("square-no-load:rise_time_s", 0.112 * 1.26, 1),        # just outside 25 %
    ("square-no-load:rise_time_s", 0.112 / 1.26, 1),
    ("square-no-load-2bar:settling_time_s", math.nan, 6),   # never settles
    ("square-no-load:steady_state_error_deg", 0.051, 9),    # the worse of the two counts
    ("sine-2s:max_error_tracking_deg", 1.2, 11),            # tracking half of claim 11
    ("tube-10m:max_error_deg", 1.3, 13),
    ("mass-5kg:max_error_last_4s_deg", 0.3, 14),
])
def test_a_number_outside_its_band_fails_only_its_claim(key, value, number):
    scores = claims.score(_metrics(**{key: value}))
    failed = [s.number for s in scores if not s.holds]
    assert number in failed
    assert set(failed) <= {number, 10}      # claim 10 is the gap of two settling times


def test_residuals_are_symmetric_in_ratio_and_diverged_runs_cost_most():
    c = claims.CLAIMS[0]
    assert c.residual(0.112 * 2) == pytest.approx(-c.residual(0.112 / 2))
    assert abs(c.residual(0.112 * 1.25)) == pytest.approx(1.0)
    assert c.residual(math.nan) == claims.DIVERGED_RESIDUAL
    # a wild number costs no more than a missing one, and no overshoot where the paper has some is a miss
    assert abs(c.residual(0.112 * 1e6)) == claims.DIVERGED_RESIDUAL == abs(c.residual(0.112 / 1e6))
    assert claims.CLAIMS[2].residual(0.0) == claims.DIVERGED_RESIDUAL
    assert claims.CLAIMS[8].residual(0.0) == 0.0 and claims.CLAIMS[8].holds(0.0)   # a bound: 0 meets it
    m = _metrics()
    m["tube-10m"]["status"] = "diverged"
    s = claims.score(m)[12]
    assert not s.holds and s.residual == claims.DIVERGED_RESIDUAL


def test_calibration_edits_keep_units_sources_and_ranges(tmp_path):
    raw = load_yaml(PROFILES["bench"], ParameterError)
    lo, hi = claims.bounds_of(raw, "muscle.damping_n_s_m")
    assert (lo, hi) == tuple(raw["muscle"]["damping_n_s_m"]["range"])
    out = claims.with_values(raw, {"muscle.damping_n_s_m": 0.5 * (lo + hi)})
    assert out["muscle"]["damping_n_s_m"]["source"] == raw["muscle"]["damping_n_s_m"]["source"]
    path = tmp_path / "p.yaml"
    claims.write_params(out, path, "# test\n")
    assert load_params(path).muscle.damping_n_s_m == 0.5 * (lo + hi)
    with pytest.raises(ParameterError, match="states no plausible range"):
        claims.bounds_of(raw, "arm.pulley_radius_m")      # stated geometry is not calibrated
    with pytest.raises(ParameterError, match="outside its plausible range"):
        load_params(path, {"muscle.damping_n_s_m": hi * 2})


def test_calibrate_refuses_bad_requests_in_one_line(cli, tmp_path):
    for args, needle in ((["--fit", "arm.pulley_radius_m"], "states no plausible range"),
                         (["--fit", "muscle.nope"], "no such entry"),
                         (["--max-evals", "0"], "--max-evals = 0"),
                         (["--profile", "ideal", "--fit", "muscle.damping_n_s_m"], "no such entry")):
        proc = cli("calibrate", *args, "-o", tmp_path / "x.yaml")
        assert proc.returncode == 2, proc.stderr
        assert needle in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
        assert not (tmp_path / "x.yaml").exists()


def test_the_documented_scoreboard_is_what_the_bench_measures():
    """docs/experiments.md's scoreboard, re-measured from fresh runs of the claims' scenarios."""
    import json
    import pathlib
    import re
    doc = (pathlib.Path(__file__).resolve().parents[1] / "docs" / "experiments.md").read_text(encoding="utf-8")
    block = doc[doc.index("<!-- scoreboard:start -->"):doc.index("<!-- scoreboard:end -->")]
    args = json.loads(re.search(r"<!-- calibrate: (\{.*?\}) -->", block).group(1))
    assert args["params"] == "models/testbed/params/bench.yaml" and not args["fitted"], "the doc must score the shipped file"
    rows = re.findall(r"^\| (\d+) \| [^|]+ \| [^|]+ \| ([^|]+) \| (yes|no) \|$", block.split("Ablation")[0], re.M)
    assert len(rows) == 14
    scores = claims.score(claims.measure(None, args["sets"], workers=2))
    for (num, twin, holds), s in zip(rows, scores):
        assert int(num) == s.number
        assert (holds == "yes") == s.holds, s
        if twin.strip() == "n/a":
            assert not math.isfinite(s.twin)
        else:
            assert float(twin) == pytest.approx(s.twin, rel=1e-3, abs=1e-6), s
