"""The log package: one reader, one resampler, the contract's fill rules."""
import math
import pathlib
import re

import numpy as np
import pytest

import pamtwin
from pamtwin.log import (HOLD_FIELDS, TIME_TOLERANCE_S, fill_references, fill_required, finite_signal,
                         gap_mask, read_log, resample, resample_signals, write_log)

PACKAGE = pathlib.Path(pamtwin.__file__).parent


def test_exactly_one_module_reads_mcap():
    pattern = re.compile(r"make_reader|mcap\.reader|mcap\.stream_reader|StreamReader|SeekingReader")
    readers = sorted(str(p.relative_to(PACKAGE)) for p in PACKAGE.rglob("*.py") if pattern.search(p.read_text()))
    assert readers == ["log/reader.py"]


@pytest.fixture
def irregular():
    rng = np.random.default_rng(11)
    t_src = np.cumsum(rng.uniform(0.2e-3, 3e-3, 400))
    x = rng.standard_normal(400)
    t_dst = np.sort(rng.uniform(t_src[0] - 0.05, t_src[-1] + 0.05, 1000))
    return t_src, x, t_dst


def test_linear_resampling_is_numpy_interp(irregular):
    t_src, x, t_dst = irregular
    assert np.array_equal(resample(t_src, x, t_dst), np.interp(t_dst, t_src, x))
    assert np.array_equal(resample(t_src, x, t_src), x)


def test_hold_takes_the_sample_at_or_before(irregular):
    t_src, x, t_dst = irregular
    t_dst = np.concatenate([t_dst, t_src[5:9], t_src[20:24] - 0.5 * TIME_TOLERANCE_S, t_src[30:34] - 1e-6])
    expect = []
    for t in t_dst:
        before = np.nonzero(t_src <= t + TIME_TOLERANCE_S)[0]
        expect.append(x[before[-1]] if before.size else x[0])  # before the first sample: the first
    assert np.array_equal(resample(t_src, x, t_dst, hold=True), expect)


def test_nan_and_gap_samples_spread_to_their_neighbour_intervals(irregular):
    t_src, x, t_dst = irregular
    x = x.copy()
    x[100] = np.nan
    gap = np.zeros(len(t_src))
    gap[250:253] = 1.0
    y = resample(t_src, x, t_dst)
    near_nan = (t_dst > t_src[99]) & (t_dst < t_src[101])
    assert np.isnan(y[near_nan]).all() and np.isfinite(y[~near_nan]).all() and near_nan.any()
    m = gap_mask({"t_s": t_src, "gap": gap}, t_dst)
    assert np.array_equal(m, (t_dst > t_src[249]) & (t_dst < t_src[253])) and m.any()
    assert not gap_mask({"t_s": t_src}, t_dst).any()
    shifted = gap_mask({"t_s": t_src, "gap": gap}, t_dst, t_src - 0.01)  # times of a lag-shifted log
    assert np.array_equal(shifted, (t_dst > t_src[249] - 0.01) & (t_dst < t_src[253] - 0.01))


def test_resample_signals_holds_commands_and_keeps_a_shared_grid(irregular):
    t_src, x, t_dst = irregular
    sig = {"t_s": t_src, "angle_rad": x, "u1_v": 5 + x, "payload_kg": np.where(t_src > t_src[200], 1.0, 0.0)}
    out = resample_signals(sig, t_dst)
    assert list(out) == ["t_s", "angle_rad", "u1_v", "payload_kg"] and np.array_equal(out["t_s"], t_dst)
    assert np.array_equal(out["angle_rad"], np.interp(t_dst, t_src, x))
    assert np.array_equal(out["u1_v"], resample(t_src, 5 + x, t_dst, hold=True))
    assert set(np.unique(out["payload_kg"])) == {0.0, 1.0} and "u1_v" in HOLD_FIELDS
    same = resample_signals(sig, t_src + 0.1 * TIME_TOLERANCE_S)
    assert same["angle_rad"] is x and same["t_s"] is not t_src  # the samples as they are, the new times


def test_finite_signal():
    sig = {"a": np.array([1.0, np.nan]), "b": np.array([np.nan, np.nan]), "c": np.array([1.0, 2.0])}
    assert finite_signal(sig, "a") is sig["a"] and finite_signal(sig, "a", complete=True) is None
    assert finite_signal(sig, "b") is None and finite_signal(sig, "missing") is None
    assert finite_signal(sig, "c", complete=True) is sig["c"]


def test_fill_rules_and_the_array_writer(tmp_path):
    t = np.arange(5) * 1e-3
    sig = {"t_s": t, "angle_rad": np.sin(t), "p1_pa": np.full(5, 2e5), "p1_ref_pa": np.full(5, 3e5)}
    filled = fill_references(dict(sig))
    assert np.array_equal(filled["angle_ref_rad"], sig["angle_rad"]) and filled["angle_ref_rad"] is not sig["angle_rad"]
    assert filled["p1_ref_pa"] is sig["p1_ref_pa"] and "p2_ref_pa" not in filled  # no p2_pa to copy
    missing = fill_required(filled, 5)
    assert "p2_ref_pa" in missing and "angle_ref_rad" not in missing and np.isnan(filled["u1_v"]).all()
    log = read_log(write_log(tmp_path / "w.mcap", sig, {"name": "w"}, {}, "hardware"))
    # in the contract's order; fields written as null (absent) in the first sample are left out
    assert list(log.signals) == ["t_s", "angle_rad", "angle_ref_rad", "p1_pa", "p1_ref_pa"] and log.source == "hardware"
    assert np.array_equal(log.signals["angle_ref_rad"], sig["angle_rad"])
    assert log.signal("u1_v") is None and log.signal("p1_pa") is log.signals["p1_pa"]
    at = log.at(t[:3] + 0.5e-3)
    assert np.array_equal(at["angle_rad"], np.interp(t[:3] + 0.5e-3, t, sig["angle_rad"]))


def test_a_killed_writer_loses_at_most_the_last_chunk(tmp_path):
    """SIGKILL after K samples: the file is read back (recovered) with the first n samples, bit for bit,
    and the K - n lost ones fit in one chunk plus the burst of samples held for the SDK (what the
    writer held in memory)."""
    import os
    import signal
    import subprocess
    import sys
    import orjson
    out, chunk = tmp_path / "killed.mcap", 16 * 1024
    script = (
        "import math, os, signal, sys\n"
        "from pamtwin.log import SAMPLE_FIELDS, RunLogWriter\n"
        f"w = RunLogWriter({str(out)!r}, {{'name': 'k'}}, {{}}, chunk_size={chunk})\n"
        "K = 5000 + 37\n"
        "for k in range(K):\n"
        "    w.write_sample({**dict.fromkeys(SAMPLE_FIELDS, 0.25), 't_s': k * 1e-3, 'angle_rad': math.sin(k / 7.0)})\n"
        "print(K, flush=True)\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, PYTHONPATH=str(PACKAGE.parent)))
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    written = int(proc.stdout)
    log = read_log(out)
    assert log.recovered and log.status == "unfinished" and log.metadata["pamtwin"]["source"] == "twin"
    n = len(log)
    k = np.arange(n)
    assert np.array_equal(log.signals["t_s"], k * 1e-3) and np.array_equal(log.signals["angle_rad"], np.sin(k / 7.0))
    from pamtwin.log import SAMPLE_FIELDS
    per_message = len(orjson.dumps({**dict.fromkeys(SAMPLE_FIELDS, 0.25), "t_s": 1.234, "angle_rad": math.sin(0.5)})) + 31
    from pamtwin.log.writer import BURST
    assert 0 < written - n and (written - n - BURST) * per_message <= chunk + per_message, (written, n)
