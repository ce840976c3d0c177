"""compare: NRMSE fit as MATLAB defines it, alignment and lag, tolerances as a CI gate, robust reading, speed."""
import io
import json
import math
import time

import numpy as np
import pytest

from pamtwin.analysis.compare import CompareError, compare_logs, compare_signals, estimate_lag, fit_percent, parse_tolerance
from pamtwin.log import SAMPLE_FIELDS, read_log, write_log


def _signals(t, angle, **kw):
    n = len(t)
    s = {k: np.zeros(n) for k in SAMPLE_FIELDS}
    s.update(t_s=t, angle_rad=angle, angle_ref_rad=angle, p1_pa=3e5 + 1e4 * angle, p2_pa=3e5 - 1e4 * angle,
             p1_ref_pa=np.full(n, 3e5), p2_ref_pa=np.full(n, 3e5), u1_v=np.full(n, 5.0), u2_v=np.full(n, 5.0))
    s.update(kw)
    return s


def _log(path, sig, source="twin"):
    write_log(path, sig, {"name": "t", "kind": "test"}, {}, source=source)
    return path


def test_fit_percent_is_matlab_nrmse():
    y = np.array([1.0, 2.0, 4.0, 3.0])
    yhat = np.array([1.5, 2.0, 3.0, 3.0])
    expect = 100 * (1 - np.linalg.norm(y - yhat) / np.linalg.norm(y - y.mean()))
    assert fit_percent(y, yhat) == pytest.approx(expect)
    assert fit_percent(y, y) == 100.0
    assert fit_percent(y, np.full(4, y.mean())) == pytest.approx(0.0)
    assert fit_percent(np.ones(5), np.ones(5)) == 100.0          # constant and equal
    assert math.isnan(fit_percent(np.ones(5), np.ones(5) * 2))  # constant y: undefined


def test_alignment_on_different_time_bases_and_lag():
    t1 = np.arange(0, 10, 0.001)
    t2 = np.arange(0.5, 12, 0.002)
    f = lambda t: np.sin(2 * np.pi * 0.7 * t) + 0.3 * np.sin(2 * np.pi * 2.3 * t)  # noqa: E731
    a = _signals(t1, f(t1))
    b = _signals(t2, f(t2 - 0.0237))  # B lags A by 23.7 ms
    res = compare_signals(a, b)
    assert res.overlap_s == pytest.approx([0.5, 9.998], abs=0.003) and res.dt_s == pytest.approx(0.002)
    assert res.alignment.dt_s == res.dt_s and res.alignment.grid[0] == res.overlap_s[0] and not res.alignment.same
    assert res.signals["angle"].fit_pct < 90
    res = compare_signals(a, b, lag=True)
    assert res.lag_s == pytest.approx(0.0237, abs=5e-4)
    assert res.signals["angle"].fit_pct > 99.5
    grid = np.arange(0, 5, 0.001)
    assert estimate_lag(grid, f(grid), f(grid + 0.010), 0.5) == pytest.approx(-0.010, abs=2e-4)


def test_gap_flagged_samples_are_left_out():
    t = np.arange(0, 2, 0.01)
    a = _signals(t, np.sin(t))
    bad = np.sin(t).copy()
    gap = np.zeros(len(t))
    bad[50:60] += 10.0
    gap[50:60] = 1
    b = _signals(t, bad, gap=gap)
    res = compare_signals(a, b)
    assert res.signals["angle"].fit_pct == 100.0 and res.excluded_samples == 10


@pytest.mark.parametrize("text,expect", [
    ("angle=0.01", ("angle", "rmse", "<", 0.01)), ("p1=rmse<5000", ("p1", "rmse", "<", 5000.0)),
    ("angle=max<0.05", ("angle", "max", "<", 0.05)), ("angle=fit>95", ("angle", "fit", ">", 95.0)),
    ("all=fit:95", ("all", "fit", ">", 95.0)), ("f1=fit>=90%", ("f1", "fit", ">", 90.0)),
])
def test_tolerance_syntax(text, expect):
    t = parse_tolerance(text)
    assert (t.signal, t.metric, t.op, t.limit) == expect


@pytest.mark.parametrize("text", ["angle", "angel=0.1", "angle=fit<95", "angle=-1", "angle=rmse>2", "angle=abc"])
def test_bad_tolerance(text):
    with pytest.raises(CompareError):
        parse_tolerance(text)


def test_ci_gate_exit_codes(cli, tmp_path):
    """(e) exit 0 inside the tolerances, 1 outside, 2 for a bad tolerance."""
    t = np.arange(0, 2, 0.001)
    a = _log(tmp_path / "a.mcap", _signals(t, 0.1 * np.sin(3 * t)), "hardware")
    b = _log(tmp_path / "b.mcap", _signals(t, 0.1 * np.sin(3 * t) + 0.001))
    ok = cli("compare", a, b, "--tolerance", "angle=0.002", "--tolerance", "p1=fit>90")
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "PASS" in ok.stdout
    bad = cli("compare", a, b, "--tolerance", "angle=0.0005", "--json")
    assert bad.returncode == 1
    res = json.loads(bad.stdout)
    assert res["pass"] is False and res["tolerances"][0]["value"] == pytest.approx(0.001)
    assert set(res) >= {"a", "b", "overlap_s", "dt_s", "samples", "lag_s", "signals", "skipped", "metrics",
                        "tolerances", "pass", "wall_s"}
    missing = cli("compare", a, b, "--tolerance", "tau_ext=1")
    assert missing.returncode == 1 and "missing -> FAIL" in missing.stdout
    assert cli("compare", a, b, "--tolerance", "angle=fit<3").returncode == 2


def test_plots_are_written(tmp_path):
    t = np.arange(0, 1, 0.001)
    a = _log(tmp_path / "a.mcap", _signals(t, np.sin(3 * t)))
    b = _log(tmp_path / "b.mcap", _signals(t, np.sin(3 * t) * 1.01))
    res = compare_logs(a, b, plot_dir=tmp_path / "plots")  # paths are read as logs
    assert (tmp_path / "plots" / "compare_angle.png").stat().st_size > 5000
    assert len(res.plots) == len(res.comparison.signals)
    assert res.a.path == str(a) and res.to_json()["plots"] == res.plots


# ---- robust reading -----------------------------------------------------------------------------
def _one_line_error(proc):
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


def test_truncated_file_is_recovered_with_a_notice(cli, tmp_path):
    t = np.arange(0, 3, 0.001)
    a = _log(tmp_path / "a.mcap", _signals(t, np.sin(t)))
    data = a.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:int(len(data) * 0.6)])
    assert read_log(cut).recovered
    proc = cli("compare", a, cut, "--tolerance", "angle=1e-9")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    notes = [ln for ln in proc.stderr.splitlines() if ln]
    assert len(notes) == 1 and "cut.mcap was not finalized" in notes[0] and "recovered" in notes[0]


def test_foreign_and_corrupt_files_are_one_line_errors(cli, tmp_path):
    from mcap.writer import Writer
    good = _log(tmp_path / "a.mcap", _signals(np.arange(0, 1, 0.01), np.zeros(100)))
    def one_message(path, schema, topic, data):
        with open(path, "wb") as fh:
            w = Writer(fh)
            w.start()
            sid = w.register_schema(name=schema, encoding="jsonschema", data=b"{}")
            cid = w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
            w.add_message(cid, log_time=0, publish_time=0, data=data)
            w.finish()
        return path

    foreign = one_message(tmp_path / "foreign.mcap", "other.Pose", "/pose", b'{"x": 1}')
    assert "no messages on /pam/sample" in _one_line_error(cli("compare", good, foreign))
    lacking = one_message(tmp_path / "lacking.mcap", "pamtwin.Sample", "/pam/sample", b'{"t_s": 0, "angle_rad": 0}')
    assert "lacks required field(s)" in _one_line_error(cli("compare", good, lacking))
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    assert "not an MCAP file" in _one_line_error(cli("replay", junk, "--mode", "open", "-o", tmp_path / "o.mcap"))
    assert "file not found" in _one_line_error(cli("fit", tmp_path / "none.mcap", "--fit", "force",
                                                   "-o", tmp_path / "f.yaml"))


def test_finalized_and_recovered_reads_agree(tmp_path):
    """The indexed read of a finalized file and the stream read of the same file without its summary."""
    t = np.arange(0, 2, 0.001)
    sig = _signals(t, np.sin(t), f1_n=np.full(len(t), np.nan))
    p = _log(tmp_path / "a.mcap", sig)
    a = read_log(p)
    data = p.read_bytes()
    cut = tmp_path / "cut.mcap"
    from mcap.reader import make_reader
    summary = make_reader(io.BytesIO(data)).get_summary()
    cid = next(c.id for c in summary.channels.values() if c.topic == "/pam/sample")
    last = max((c for c in summary.chunk_indexes if cid in c.message_index_offsets), key=lambda c: c.chunk_start_offset)
    cut.write_bytes(data[:last.chunk_start_offset + 64])  # the full chunks before the last one of samples, no summary
    b = read_log(cut)
    assert not a.recovered and b.recovered and b.metadata["pamtwin"] == a.metadata["pamtwin"]
    n = len(b)
    assert list(a.signals) == list(b.signals) and len(a) == len(t) and 0.8 * len(t) < n < len(t)
    for k in a.signals:
        assert np.array_equal(a.signals[k], np.asarray(sig[k], float), equal_nan=True)
        assert np.array_equal(a.signals[k][:n], b.signals[k], equal_nan=True)


def test_samples_are_put_in_log_time_order(tmp_path):
    from pamtwin.log import RunLogWriter
    p = tmp_path / "shuffled.mcap"
    t = np.arange(20) * 0.01
    order = np.random.default_rng(3).permutation(20)
    with RunLogWriter(p, {}, {}) as w:
        for i in order:
            w.write_sample({**{k: 0.0 for k in SAMPLE_FIELDS}, "t_s": float(t[i]), "angle_rad": float(i)})
    log = read_log(p)
    assert np.array_equal(log.signals["t_s"], t) and np.array_equal(log.signals["angle_rad"], np.arange(20.0))


def test_nan_literals_and_bad_messages(tmp_path):
    """NaN literals (written by some JSON encoders) read as NaN; a message that is not JSON is named."""
    from mcap.writer import Writer
    from pamtwin.errors import LogError

    def write(path, payloads):
        with open(path, "wb") as fh:
            w = Writer(fh)
            w.start()
            sid = w.register_schema(name="pamtwin.Sample", encoding="jsonschema", data=b"{}")
            cid = w.register_channel(topic="/pam/sample", message_encoding="json", schema_id=sid)
            for i, d in enumerate(payloads):
                w.add_message(cid, log_time=i * 1000000, publish_time=i * 1000000, data=d)
            w.finish()
        return path

    fields = ", ".join(f'"{k}": 0' for k in SAMPLE_FIELDS if k not in ("t_s", "f1_n"))
    rows = [f'{{"t_s": {i * 1e-3}, "f1_n": {"NaN" if i == 1 else 2.0}, {fields}}}'.encode() for i in range(3)]
    log = read_log(write(tmp_path / "nan.mcap", rows))
    assert np.array_equal(log.signals["f1_n"], [2.0, np.nan, 2.0], equal_nan=True)
    with pytest.raises(LogError, match="message at log_time 1000000 on /pam/sample is not JSON"):
        read_log(write(tmp_path / "bad.mcap", [rows[0], b"{not json", rows[2]]))


def test_compare_two_60s_logs_at_1khz_is_fast(tmp_path, capsys):
    """Two 60 s logs at 1 kHz: measured and reported, loosely bounded (no tight timed assert)."""
    t = np.arange(60000) * 1e-3
    a = _log(tmp_path / "a.mcap", _signals(t, 0.2 * np.sin(2 * np.pi * 0.5 * t)))
    b = _log(tmp_path / "b.mcap", _signals(t, 0.2 * np.sin(2 * np.pi * 0.5 * (t - 0.004))))
    w0 = time.perf_counter()
    res = compare_logs(a, b, lag=True)
    wall = time.perf_counter() - w0
    with capsys.disabled():
        print(f"\n[compare] two 60 s logs at 1 kHz: read + compare + lag in {wall:.2f} s")
    assert res.comparison.samples > 59990 and res.comparison.lag_s == pytest.approx(0.004, abs=3e-4)
    assert wall < 60  # a sanity bound only; the target (< 5 s) is reported above
