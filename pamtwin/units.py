"""The one place where edge units (degrees, bar) meet SI.

Scenario files, command-line options, printed summaries, tables and plots
speak degrees and bar (gauge where the name says so); everything inside is
SI with absolute pressures.  Each conversion at an edge goes through one of
these functions, which take floats or NumPy arrays alike.
"""
import math

BAR_PA = 1e5
_DEG_PER_RAD = 180.0 / math.pi   # as math.degrees and np.degrees: the same bits


def deg_to_rad(x):
    """Degrees to radians.

    >>> deg_to_rad(180.0) == math.pi
    True
    """
    return x * math.pi / 180.0


def rad_to_deg(x):
    """Radians to degrees, bit for bit as ``math.degrees`` (and ``np.degrees`` on arrays).

    >>> rad_to_deg(math.pi / 2)
    90.0
    """
    return x * _DEG_PER_RAD


def bar_to_pa(x):
    """A pressure difference (or an absolute pressure) in bar to Pa."""
    return x * BAR_PA


def pa_to_bar(x):
    """A pressure difference (or an absolute pressure) in Pa to bar."""
    return x / BAR_PA


def bar_gauge_to_pa_abs(x_bar, atmospheric_pa):
    """Gauge bar to absolute Pa.

    >>> bar_gauge_to_pa_abs(2.0, 101325.0)
    301325.0
    """
    return x_bar * BAR_PA + atmospheric_pa


def pa_abs_to_bar_gauge(p_pa, atmospheric_pa):
    """Absolute Pa to gauge bar.

    >>> pa_abs_to_bar_gauge(301325.0, 101325.0)
    2.0
    """
    return (p_pa - atmospheric_pa) / BAR_PA
