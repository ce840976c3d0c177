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
                         (["--batch", "0"], "--batch = 0"),
                         (["--batch", "129"], "--batch = 129"),
                         (["--batch", "two"], "--batch"),
                         (["--updating", "lazy"], "--updating"),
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


def _plain(o):
    """Scores and cost histories comparable with ``==``: a missing number (NaN) equals a missing number."""
    if isinstance(o, float) and math.isnan(o):
        return "nan"
    if isinstance(o, dict):
        return {k: _plain(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_plain(v) for v in o]
    return o


@pytest.mark.parametrize("updating", claims.UPDATING)
def test_batched_calibration_equals_unbatched(monkeypatch, updating):
    """``calibrate(batch=N)``: the same fitted values, scores, cost, evaluations and cost history as one run
    at a time, bit for bit; every run went through a batch of one model structure (the tube its own), none
    one by one; the first generation (and with ``deferred`` every generation) was measured together."""
    from pamtwin.batch import structure_key
    from pamtwin.run.loop import scenario_params
    from pamtwin.run.scenario import load_scenario
    calls = []
    real_run, real_batch = claims._run, claims._run_batch

    def batch_call(jobs):       # the structures of its members, read while their parameter files exist
        keys = {structure_key(scenario_params(load_scenario(name, list(sets)))) for name, sets in jobs}
        calls.append(("batch", jobs, len(keys)))
        return real_batch(jobs)
    monkeypatch.setattr(claims, "_run", lambda job: calls.append(("single", [job], 1)) or real_run(job))
    monkeypatch.setattr(claims, "_run_batch", batch_call)
    names = ["muscle.damping_n_s_m", "tendon.stiffness_n_m"]
    scenarios = ("square-no-load", "wide-25deg-arm", "tube-10m")
    out, runs, notes = {}, {}, []
    for batch in (None, 4):
        calls.clear()
        history = []
        values, scores, cost, n = claims.calibrate(PROFILES["bench"], names, 13, 1, lambda k, c: history.append((k, c)),
                                                   ["duration_s=1.5"], batch=batch, updating=updating,
                                                   scenarios=scenarios, note=notes.append)
        out[batch] = _plain((values, [s.__dict__ for s in scores], cost, n, history))
        runs[batch] = list(calls)
    assert out[4] == out[None]
    history = out[None][4]
    assert len(history) == 13 and len({c for _, c in history}) > 1, "the fit must move for the test to mean much"
    assert notes == []
    assert {kind for kind, _, _ in runs[None]} == {"single"}
    assert {kind for kind, _, _ in runs[4]} == {"batch"}
    # as many runs either way (a candidate is measured once), at most 4 members a batch, one structure each
    assert sum(len(j) for _, j, _ in runs[4]) == sum(len(j) for _, j, _ in runs[None])
    assert all(1 <= len(j) <= 4 and keys == 1 for _, j, keys in runs[4])
    # the first generation's 6 candidates (the file's values among them) in the first 5 batches: 12 + 6 tube runs
    first = runs[4][:5]
    assert sum(len(j) for _, j, _ in first) == 18 and len({sets for _, j, _ in first for _, sets in j}) == 6
    if updating == "deferred":      # the second generation, together too
        assert len(runs[4]) == 10 and len({sets for _, j, _ in runs[4][5:] for _, sets in j}) == 6
    else:                           # each trial after it alone: its 2 + 1 runs
        assert [len(j) for _, j, _ in runs[4][5:]] == [2, 1] * 6


def test_unbatchable_runs_fall_back_one_by_one_and_say_so():
    """Runs that cannot share a batch (the Python kernel) run one by one with the same metrics, and the
    note says which and why."""
    sets = ["params.sim.kernel=python", "duration_s=0.3"]
    one = claims.measure_many([None], sets, scenarios=("square-no-load",))
    notes = []
    many = claims.measure_many([None], sets, scenarios=("square-no-load",), batch=2, note=notes.append)
    assert _plain(many) == _plain(one) and one[0]["square-no-load"]["status"] == "complete"
    assert len(notes) == 1 and notes[0].startswith("square-no-load: run one by one") and "native kernel" in notes[0]


def test_calibrate_batch_on_the_command_line_prints_what_it_prints_without(cli):
    """``pamtwin calibrate --batch 7``: the same JSON (values, cost, scoreboard) as without, exit 0, nothing
    on stderr."""
    import json
    got = {}
    for extra in ([], ["--batch", "7"]):
        proc = cli("calibrate", "--max-evals", "1", "--json", "-q", *extra)
        assert proc.returncode == 0 and proc.stderr == "", proc.stderr
        got[bool(extra)] = json.loads(proc.stdout)
    assert got[True] == got[False] and got[True]["evaluations"] == 1
