"""The error measure of tools/integrator_table.py: zero against itself, exact for a known offset, and
first order for explicit Euler."""
import dataclasses
import importlib.util
import math
import pathlib
import sys

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("integrator_table", ROOT / "tools" / "integrator_table.py")
table = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = table      # its dataclass looks its module up
_spec.loader.exec_module(table)


def test_error_measure():
    ref = table.run("open-loop-steps", *table.REFERENCE, duration_s=0.8)     # a 0.1 s valve pulse at 0.5 s
    assert math.degrees(np.ptp(ref.angle_rad)) > 1.0 and ref.simulated_s == pytest.approx(0.8)
    zero = {"max_angle_deg": 0.0, "rms_angle_deg": 0.0, "max_pressure_kpa": 0.0}
    assert table.trajectory_error(ref, table.run("open-loop-steps", *table.REFERENCE, duration_s=0.8)) == zero

    # a known difference: 0.01 deg on one sample, 0.003 deg on all the others, 2 kPa on one pressure
    n = len(ref.t_s)
    da = np.full(n, 0.003)
    da[n // 3] = 0.01
    dp = np.zeros((n, 2))
    dp[n // 2, 1] = -2e3
    known = dataclasses.replace(ref, angle_rad=ref.angle_rad + np.radians(da), pressures_pa=ref.pressures_pa + dp)
    err = table.trajectory_error(ref, known)
    assert err["max_angle_deg"] == pytest.approx(0.01, rel=1e-9)
    assert err["rms_angle_deg"] == pytest.approx(math.sqrt(((n - 1) * 0.003 ** 2 + 0.01 ** 2) / n), rel=1e-9)
    assert err["max_pressure_kpa"] == pytest.approx(2.0, rel=1e-9)

    # explicit Euler is first order: halving the step about halves every error (the muscle length's
    # exact relaxation step, pamtwin.physics.tendon, adds a part of higher order: 0.45 on the angle)
    coarse = table.trajectory_error(ref, table.run("open-loop-steps", "euler", 0.5e-3, duration_s=0.8))
    fine = table.trajectory_error(ref, table.run("open-loop-steps", "euler", 0.25e-3, duration_s=0.8))
    for key in zero:
        assert coarse[key] > 0.0
        assert 0.4 < fine[key] / coarse[key] < 0.6, key     # first order (second would give 0.25)

    with pytest.raises(ValueError, match="same time grid"):
        table.trajectory_error(ref, dataclasses.replace(ref, t_s=ref.t_s[:-1]))


def test_candidate_steps_must_divide_the_control_period():
    assert table.divides(0.5e-3, 1e-3) and table.divides(1e-3, 1e-3) and table.divides(0.25e-3, 1e-3)
    assert not table.divides(0.3e-3, 1e-3) and not table.divides(2e-3, 1e-3)
