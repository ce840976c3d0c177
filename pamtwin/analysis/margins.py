"""Loop analysis on the twin: each loop of the cascade measured by a multisine at its break point.

A control engineer's first question about a cascade is whether each loop is
stable with margin and whether the inner loops are faster than the outer
one.  :func:`measure_margins` answers it on the twin itself, with its full
physics (valve lag and flow limits, braid friction, the line, the sensors):

1. the scenario runs to the operating point ``at_s``; from there its
   reference is held, and the loop settles for ``settle_s``;
2. a periodic multisine ``d`` (one period of :data:`PERIOD_S`, lines
   log-spaced from :data:`F_MIN_HZ` to :data:`F_MAX_HZ`, Schroeder phases)
   is added at the loop's break point (:class:`controllers.cascade.LoopBreak`):
   the controller's output ``c`` becomes ``u = c + d``;
3. after one period of warm-up, ``periods`` periods are averaged and
   transformed; at each excited line ``L = -C / U`` (the loop broken there,
   negative-feedback convention), or for the torque loop ``T = tau / tau_ref``
   (the twin's joint torque ``R (F1 - F2)`` against the applied reference),
   whose equivalent unity-feedback loop ``T / (1 - T)`` gives its margins.

Each loop's linear-model figures come from the design's own models
(:func:`model_responses`): the pressure loop is the discrete H-infinity
controller on the zero-order-hold integrator of eq. (37); the torque loop is
that pressure loop closed (eq. 37 with exact linearization: the torque
follows the pressure references); the position loop is the GPC's RST law
(eq. 36) on its CARIMA double integrator times the closed pressure loop.

:func:`loop_margins` reads crossover, gain margins (upper and lower: a
conditionally stable loop such as a double integrator under a controller
with integral action has both) and phase margin off a sampled frequency
response; it is checked against analytic loops in ``tests/test_margins.py``.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable, Sequence

import numpy as np

from pamtwin.errors import ScenarioError

#: Multisine period, s (the frequency resolution is its inverse).
PERIOD_S = 2.0
F_MIN_HZ = 0.5
F_MAX_HZ = 250.0
N_LINES = 60
LOOPS = ("pressure_1", "pressure_2", "torque", "position")
#: RMS of the excitation at each break point: small against the signals there at the operating point
#: (position: rad/s^2 of the GPC's command; torque: N m; pressure: Pa/s of the desired rate).
DEFAULT_RMS = {"position": 4.0, "torque": 0.5, "pressure_1": 3.0e5, "pressure_2": 3.0e5}


@dataclasses.dataclass(frozen=True)
class FrequencyResponse:
    """A loop's frequency response at ``freq_hz`` (complex, negative-feedback loop gain)."""
    freq_hz: np.ndarray
    response: np.ndarray


@dataclasses.dataclass(frozen=True)
class LoopMargins:
    """Stability figures of one loop.

    ``crossover_hz``: where ``|L|`` falls through 1 (the highest such
    frequency); ``gain_margin``: the factor by which the gain may grow
    before instability (``inf`` when the phase never reaches -180 deg above
    crossover); ``gain_margin_lower``: the factor (< 1) to which it may
    shrink (``0`` when nothing bounds it); ``phase_margin_deg``: 180 deg plus
    the phase at crossover.
    """
    crossover_hz: float
    gain_margin: float
    gain_margin_lower: float
    phase_margin_deg: float

    def as_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in dataclasses.asdict(self).items()}


def _wrap_deg(x):
    return (np.asarray(x) + 180.0) % 360.0 - 180.0


def loop_margins(fr: FrequencyResponse) -> LoopMargins:
    """Crossover, gain margins and phase margin of a sampled loop gain (interpolated in log frequency)."""
    f = np.asarray(fr.freq_hz, dtype=float)
    L = np.asarray(fr.response, dtype=complex)
    order = np.argsort(f)
    f, L = f[order], L[order]
    lf, lm = np.log(f), np.log(np.abs(L))
    ph = np.degrees(np.unwrap(np.angle(L)))
    wc, pm = math.nan, math.nan
    for i in range(len(f) - 1, 0, -1):          # the highest downward crossing of |L| = 1
        if lm[i - 1] >= 0.0 > lm[i]:
            s = lm[i - 1] / (lm[i - 1] - lm[i])
            wc = math.exp(lf[i - 1] + s * (lf[i] - lf[i - 1]))
            pm = float(_wrap_deg(ph[i - 1] + s * (ph[i] - ph[i - 1]) + 180.0))
            break
    upper, lower = math.inf, 0.0
    r = _wrap_deg(ph + 180.0)                   # 0 where the phase is -180 (mod 360)
    for i in range(len(f) - 1):
        if (r[i] == 0.0 or r[i] * r[i + 1] < 0.0) and abs(r[i + 1] - r[i]) < 180.0:
            s = 0.0 if r[i] == 0.0 else r[i] / (r[i] - r[i + 1])
            m = math.exp(lm[i] + s * (lm[i + 1] - lm[i]))
            if m < 1.0:
                upper = min(upper, 1.0 / m)
            else:
                lower = max(lower, 1.0 / m)
    return LoopMargins(float(wc), float(upper), float(lower), pm)


# ---- the excitation and its estimate -----------------------------------------------------
def multisine(dt: float, rms: float, period_s: float = PERIOD_S, f_min_hz: float = F_MIN_HZ,
              f_max_hz: float = F_MAX_HZ, n_lines: int = N_LINES) -> tuple[np.ndarray, np.ndarray]:
    """One period of a Schroeder-phased multisine of RMS ``rms``; returns ``(samples, excited FFT bins)``."""
    n = int(round(period_s / dt))
    df = 1.0 / (n * dt)
    hi = min(f_max_hz, 0.45 / dt)
    bins = np.unique(np.round(np.geomspace(f_min_hz / df, hi / df, n_lines)).astype(int))
    bins = bins[bins >= 1]
    K = len(bins)
    phases = -np.pi * np.arange(K) * (np.arange(K) + 1) / K
    t = np.arange(n) * dt
    x = np.sum(np.cos(2 * np.pi * np.outer(bins * df, t) + phases[:, None]), axis=0)
    return x * (rms / np.sqrt(np.mean(x**2))), bins


def spectra(x: np.ndarray, n_period: int, periods: int, bins: np.ndarray) -> np.ndarray:
    """Mean of the last ``periods`` periods of ``x``, at the FFT ``bins`` of one period."""
    tail = np.asarray(x, dtype=float)[-n_period * periods:].reshape(periods, n_period).mean(axis=0)
    return np.fft.rfft(tail)[bins]


def identify(run: Callable[[np.ndarray], dict], dt: float, rms: float, lead_samples: int, periods: int = 3,
             ratio: Callable[[dict, np.ndarray], np.ndarray] | None = None) -> FrequencyResponse:
    """Excite a system at its break point and estimate the loop there.

    ``run(excitation)`` runs the loop with ``excitation`` added at the break
    (zeros for ``lead_samples``, then one warm-up period and ``periods``
    measured ones) and returns ``{"u": applied, "c": controller output, ...}``
    per control period.  The estimate is ``-C / U`` at the excited lines, or
    ``ratio(spectra, bins)`` where given (the torque loop's ``T``).
    """
    one, bins = multisine(dt, rms)
    n = len(one)
    exc = np.concatenate([np.zeros(lead_samples), np.tile(one, periods + 1)])
    rec = run(exc)
    spec = {k: spectra(np.asarray(v)[: len(exc)], n, periods, bins) for k, v in rec.items()}
    resp = ratio(spec, bins) if ratio is not None else -spec["c"] / spec["u"]
    return FrequencyResponse(bins / (n * dt), resp)


# ---- the design's linear models ---------------------------------------------------------
def _freqz_zinv(num, den, z):
    """``num(z^-1) / den(z^-1)`` (ascending powers) at the points ``z``."""
    zi = 1.0 / z
    return np.polyval(np.asarray(num)[::-1], zi) / np.polyval(np.asarray(den)[::-1], zi)


def model_responses(cfg, freq_hz: np.ndarray) -> dict[str, np.ndarray]:
    """The design's loop gains at ``freq_hz`` for a :class:`controllers.CascadeController` ``cfg``.

    Keys as :data:`LOOPS`; ``torque`` is the closed pressure loop's
    equivalent loop (which is the pressure loop itself: eq. (37) linearized
    exactly makes the torque follow the pressure references).
    """
    h = cfg.hinf
    T = float(h.sample_time_s)
    z = np.exp(2j * np.pi * np.asarray(freq_hz) * T)
    AK, BK, CK, DK = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (h.AKd, h.BKd, h.CKd, h.DKd))
    nk = AK.shape[0]
    K = np.array([(CK @ np.linalg.solve(zz * np.eye(nk) - AK, BK) + DK)[0, 0] if nk else DK[0, 0] for zz in z])
    P = T / (z - 1.0)                                       # ZOH of x' = u
    Lp = -K * P
    Tp = Lp / (1.0 + Lp)
    d = cfg.gpc.design
    rst = d.rst()
    b_rad = np.asarray(d.b) / (d.scale if cfg.config.gpc_error_units == "deg" else 1.0)
    scale = d.scale
    Lg = (_freqz_zinv(rst.R, np.convolve(rst.S, [1.0, -1.0]), z)
          * scale * _freqz_zinv(np.concatenate([[0.0], b_rad]), d.a, z))
    return {"pressure_1": Lp, "pressure_2": Lp, "torque": Lp, "position": Lg * Tp}


def model_margins(cfg) -> dict[str, LoopMargins]:
    f = np.geomspace(0.01, 0.499 / cfg.config.sample_time_s, 6000)
    return {k: loop_margins(FrequencyResponse(f, v)) for k, v in model_responses(cfg, f).items()}


# ---- on the twin ------------------------------------------------------------------------
@dataclasses.dataclass
class MarginsReport:
    scenario: str
    at_s: float
    loops: dict[str, LoopMargins]
    model: dict[str, LoopMargins]
    responses: dict[str, FrequencyResponse]
    model_responses: dict[str, FrequencyResponse]

    @staticmethod
    def _separation(m: dict[str, LoopMargins]) -> float:
        inner = min(m["pressure_1"].crossover_hz, m["pressure_2"].crossover_hz)
        return inner / m["position"].crossover_hz

    @property
    def separation(self) -> float:
        return self._separation(self.loops)

    @property
    def separation_model(self) -> float:
        return self._separation(self.model)

    def as_dict(self) -> dict:
        def num(x):
            return x if math.isfinite(x) else None
        return {"scenario": self.scenario, "at_s": self.at_s,
                "loops": {k: dict(v.as_dict(), model=self.model[k].as_dict()) for k, v in self.loops.items()},
                "separation": num(self.separation), "separation_model": num(self.separation_model)}


def _loop_runner(sc, p, point: str, k_at: int):
    """``run(excitation)`` for :func:`identify`: the scenario on a fresh twin with the break at ``point``."""
    from controllers.cascade import LoopBreak
    from pamtwin.run.loop import ArrayCollector, prepare, run_loop
    from pamtwin.run.session import open_twin

    def run(exc: np.ndarray) -> dict:
        n = len(exc)
        sc_n = dataclasses.replace(sc, duration_s=(n + 1) * p.sim.control_dt_s)
        twin = open_twin(p)
        try:
            driver = prepare(sc_n, twin, p)     # a cascade: measure_margins checked the scenario's controller
            ctrl = driver.ctrl
            driver.ref_rad[k_at:] = driver.ref_rad[min(k_at, len(driver.ref_rad) - 1)]
            driver.ref_list = driver.ref_rad.tolist()
            lb = LoopBreak(point, exc)
            ctrl.torque_loop.loop_break = lb
            col = ArrayCollector(("f1_n", "f2_n"))
            run_loop(twin, driver, n, [col])
        finally:
            twin.close()
        a = col.arrays()
        return {"u": np.array(lb.applied), "c": np.array(lb.controller_out),
                "tau": p.arm.pulley_radius_m * (a["f1_n"] - a["f2_n"])}
    return run


def _torque_ratio(spec: dict, bins) -> np.ndarray:
    """The torque loop's equivalent open loop ``T / (1 - T)``, ``T = tau / tau_ref`` (its delay is in the phase)."""
    T = spec["tau"] / spec["u"]
    return T / (1.0 - T)


def measure_margins(sc, params=None, at_s: float = 0.0, settle_s: float = 1.0, periods: int = 3,
                    rms_scale: float = 1.0, loops: Sequence[str] = LOOPS, progress=None) -> MarginsReport:
    """Measure each loop of ``sc``'s cascade on the twin at the operating point ``at_s`` (module docstring)."""
    from controllers.cascade import CascadeController
    from pamtwin.run.drivers import ClosedLoopDriver
    from pamtwin.run.loop import prepare, scenario_params
    from pamtwin.run.session import open_twin
    if sc.kind != "closed-loop":
        raise ScenarioError(f"kind = {sc.kind!r}: margins measures a closed loop (kind: closed-loop)")
    if not (math.isfinite(at_s) and 0.0 <= at_s <= sc.duration_s):
        raise ScenarioError(f"--at = {at_s:g}: must lie in the scenario's run, 0..{sc.duration_s:g} s")
    if not (math.isfinite(rms_scale) and 0.0 < rms_scale <= 100.0):
        raise ScenarioError(f"--amplitude = {rms_scale:g}: must be in (0, 100]")
    p = scenario_params(sc, params)
    dt = p.sim.control_dt_s
    k_at = int(round(at_s / dt))
    lead = k_at + int(round(settle_s / dt))
    twin = open_twin(p)
    try:
        driver = prepare(sc, twin, p)
        if not isinstance(driver, ClosedLoopDriver):
            raise ScenarioError("margins: needs a closed-loop scenario")
        if not isinstance(driver.ctrl, CascadeController):
            raise ScenarioError(f"controller.type = {driver.cs.type!r}: margins measures the cascade's loops "
                                "(controller.type = cascade)")
        cfg = driver.ctrl
        model = model_margins(cfg)
        f_model = np.geomspace(0.1, 0.499 / dt, 2000)
        mresp = {k: FrequencyResponse(f_model, v) for k, v in model_responses(cfg, f_model).items()}
    finally:
        twin.close()
    measured, resp = {}, {}
    for i, name in enumerate(loops):
        run = _loop_runner(sc, p, name, k_at)
        ratio = _torque_ratio if name == "torque" else None
        fr = identify(run, dt, DEFAULT_RMS[name] * rms_scale, lead, periods, ratio)
        resp[name] = fr
        measured[name] = loop_margins(fr)
        if progress is not None:
            progress(i + 1, name)
    return MarginsReport(sc.name, float(at_s), measured, model, resp, mresp)


# ---- the report -------------------------------------------------------------------------
def format_report(r: MarginsReport) -> str:
    def g(x, fmt):
        return "n/a" if not math.isfinite(x) else (f"{x:{fmt}}")
    lines = [f"{r.scenario} at t = {r.at_s:g} s: loops measured on the twin (model: the design's linear model)",
             f"{'loop':12s} {'crossover Hz':>17s} {'gain margin':>17s} {'lower gain margin':>19s} {'phase margin deg':>19s}"]
    for k, m in r.loops.items():
        d = r.model[k]
        lines.append(f"{k:12s} {g(m.crossover_hz, '.2f'):>7s} ({g(d.crossover_hz, '.2f'):>7s}) "
                     f"{g(m.gain_margin, '.2f'):>7s} ({g(d.gain_margin, '.2f'):>7s}) "
                     f"{g(m.gain_margin_lower, '.3f'):>8s} ({g(d.gain_margin_lower, '.3f'):>8s}) "
                     f"{g(m.phase_margin_deg, '.1f'):>8s} ({g(d.phase_margin_deg, '.1f'):>8s})")
    lines.append(f"separation (inner crossover / position crossover): {g(r.separation, '.2f')} "
                 f"(model {g(r.separation_model, '.2f')})")
    return "\n".join(lines)


def plot_bode(r: MarginsReport, folder) -> list:
    """One Bode plot per loop (measured lines and the model's curve); returns the PNG paths."""
    import pathlib
    from pamtwin.analysis.plots import pyplot
    from pamtwin.outputs import save_figure
    plt = pyplot()
    folder = pathlib.Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for name, fr in r.responses.items():
        md = r.model_responses[name]
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 6), sharex=True)
        a1.loglog(md.freq_hz, np.abs(md.response), color="0.5", lw=1.5, label="design model")
        a1.loglog(fr.freq_hz, np.abs(fr.response), "o-", ms=3.5, color="C0", lw=1, label="twin (measured)")
        a1.axhline(1.0, color="k", lw=0.6)
        ph_m = np.degrees(np.unwrap(np.angle(md.response)))
        ph_t = np.degrees(np.unwrap(np.angle(fr.response)))
        # put both phases on the branch that has -180 deg at the same place
        ph_m -= 360.0 * np.round((ph_m[len(ph_m) // 2] - _wrap_deg(ph_m[len(ph_m) // 2])) / 360.0)
        ph_t -= 360.0 * np.round((ph_t[len(ph_t) // 2] - _wrap_deg(ph_t[len(ph_t) // 2])) / 360.0)
        a2.semilogx(md.freq_hz, ph_m, color="0.5", lw=1.5)
        a2.semilogx(fr.freq_hz, ph_t, "o-", ms=3.5, color="C0", lw=1)
        a2.axhline(-180.0, color="k", lw=0.6)
        m = r.loops[name]
        for ax in (a1, a2):
            if math.isfinite(m.crossover_hz):
                ax.axvline(m.crossover_hz, color="C3", lw=0.8, ls="--")
        a1.set_ylabel("|L|")
        a2.set_ylabel("phase of L, deg")
        a2.set_xlabel("frequency, Hz")
        title = {"torque": "torque loop (equivalent open loop T/(1-T))"}.get(name, f"{name.replace('_', ' ')} loop")
        a1.set_title(f"{r.scenario}: {title}\ncrossover {m.crossover_hz:.2f} Hz, gain margin "
                     f"{m.gain_margin:.2f}, phase margin {m.phase_margin_deg:.0f} deg", fontsize=10)
        a1.legend(loc="lower left", fontsize=8)
        a1.grid(True, which="both", alpha=0.3)
        a2.grid(True, which="both", alpha=0.3)
        fig.tight_layout()
        path = save_figure(fig, folder / f"margins-{r.scenario}-{name}.png", dpi=110)
        plt.close(fig)
        out.append(path)
    return out
