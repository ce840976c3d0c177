"""``DIR/robustness.md``: where each controller breaks, from a sweep's grid studies.

A *study* is one grid block: one numeric *axis* key (payload mass, tube
length, a mismatch percentage...) crossed with the controller types.  On each
side of the study's nominal point (the axis value closest to 0), a
controller *breaks* at the first value, walking away from nominal, where the
run diverges or fails, or where the metric (max |error| by default) exceeds
``threshold_deg``; the report also gives the first value where the error is
more than ``ratio`` times the controller's own nominal error, and the
first divergence.
"""
from __future__ import annotations

import math
import pathlib
import time

from pamtwin.campaigns.plots import plot_name
from pamtwin.campaigns.spec import ReportSettings, SweepSpec


def _num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _f(v, nd=2):
    return f"{v:.{nd}f}" if _num(v) else "n/a"


def _g(v):
    return f"{v:g}" if _num(v) else str(v)


def study_axes(spec: SweepSpec) -> dict[str, str | None]:
    """Study name -> its axis key (the one numeric key with several values, other than controller.type)."""
    out = {}
    for study in spec.grid:
        cand = [k for k, vs in study.axes.items()
                if k != "controller.type" and len(vs) > 1 and all(_num(v) for v in vs)]
        out[study.name] = cand[0] if len(cand) == 1 else None
    return out


def analyse(rows: list[dict], axis: str, settings: ReportSettings) -> dict:
    """Per controller type: nominal value and error, and the break points on each side."""
    metric, thr, ratio = settings.metric, settings.threshold_deg, settings.ratio
    res = {}
    for ct in sorted({r.get("controller_type") or "?" for r in rows}):
        pts = sorted((r[axis], r) for r in rows if (r.get("controller_type") or "?") == ct and _num(r.get(axis)))
        if not pts:
            continue
        nominal_v = min((v for v, _ in pts), key=lambda v: (abs(v), v))
        nominal_r = next(r for v, r in pts if v == nominal_v)
        e0 = nominal_r.get(metric) if nominal_r["status"] == "complete" else math.nan
        sides = {}
        for side, seq in (("up", [(v, r) for v, r in pts if v > nominal_v]),
                          ("down", sorted(((v, r) for v, r in pts if v < nominal_v), key=lambda x: -x[0]))):
            if not seq:
                continue
            bad = lambda r: r["status"] != "complete" or not _num(r.get(metric))  # noqa: E731
            first = lambda pred: next((v for v, r in seq if pred(r)), None)  # noqa: E731
            worst = max((r.get(metric) for _, r in seq if not bad(r)), default=math.nan)
            sides[side] = {
                "range": (seq[0][0], seq[-1][0]),
                "exceeds": first(lambda r: bad(r) or r[metric] > thr),
                "ratio": first(lambda r: bad(r) or (_num(e0) and r[metric] > ratio * e0)),
                "diverges": first(lambda r: r["status"] == "diverged"),
                "fails": first(lambda r: r["status"] == "failed"),
                "stops": first(lambda r: r.get("hit_stop") is True),
                "worst": worst,
            }
        table = [(v, r["status"], r.get(metric)) for v, r in pts]
        res[ct] = {"nominal": nominal_v, "nominal_error": e0, "nominal_status": nominal_r["status"],
                   "sides": sides, "table": table}
    return res


def _sentence(ct, axis, a, settings: ReportSettings) -> str:
    thr = settings.threshold_deg
    if a["nominal_status"] != "complete":
        return f"- **{ct}**: the nominal run ({axis} = {_g(a['nominal'])}) itself {a['nominal_status']}."
    parts = []
    if a["nominal_error"] > thr:
        parts.append(f"already above {thr:g} deg at nominal")
    for side, s in a["sides"].items():
        word = "increasing" if side == "up" else "decreasing"
        lo, hi = s["range"]
        bits = []
        if s["exceeds"] is None:
            bits.append(f"holds up to {_g(hi)} (worst {_f(s['worst'])} deg)")
        elif a["nominal_error"] <= thr:
            prev = [v for v, _, _ in a["table"] if (v < s["exceeds"] if side == "up" else v > s["exceeds"])]
            last_ok = (max(prev) if side == "up" else min(prev)) if prev else a["nominal"]
            bits.append(f"**breaks at {_g(s['exceeds'])}** (last value within {thr:g} deg: {_g(last_ok)})")
        if s["diverges"] is not None:
            bits.append(f"diverges from {_g(s['diverges'])}")
        elif s["fails"] is not None:
            bits.append(f"fails from {_g(s['fails'])}")
        else:
            bits.append("no divergence detected")
        if s["stops"] is not None:
            bits.append(f"unstable: hits the mechanical stops from {_g(s['stops'])}")
        if s["ratio"] is not None:
            bits.append(f"error above {settings.ratio:g}x its nominal from {_g(s['ratio'])}")
        parts.append(f"{word} `{axis}`: " + ", ".join(bits))
    return (f"- **{ct}** (nominal max error {_f(a['nominal_error'])} deg at {_g(a['nominal'])}): "
            + "; ".join(parts) + ".")


def write_report(spec: SweepSpec, rows: list[dict], outdir: pathlib.Path) -> pathlib.Path:
    """Write ``DIR/<name>.md`` from the table's rows of this sweep; returns its path."""
    s = spec.report
    metric, thr = s.metric, s.threshold_deg
    axes = study_axes(spec)
    lines = [f"# {spec.name}: where each controller breaks", "",
             spec.description.strip() or "", "",
             f"Base scenario `{pathlib.Path(spec.base).name}`" + (f", {spec.duration_s:g} s" if spec.duration_s else "")
             + (", fixed " + ", ".join(f"`{k}={_g(v)}`" for k, v in spec.sets.items()) if spec.sets else "")
             + (f"; metrics from t = {spec.metrics.t_start_s:g} s" if spec.metrics.t_start_s else "") + ".",
             f"A controller *breaks* where `{metric}` exceeds **{thr:g} deg** or the run diverges/fails "
             f"(walking away from the nominal point on each side); the report also gives where the error "
             f"passes {s.ratio:g}x the controller's own nominal error.  Table: `results.csv`; figures: `plots/`.",
             f"Generated {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} from {len(rows)} rows.", ""]
    n_bad = {st: sum(r["status"] == st for r in rows) for st in ("diverged", "failed")}
    lines += [f"Runs: {len(rows)} points, {sum(r['status'] == 'complete' for r in rows)} complete, "
              f"{n_bad['diverged']} diverged, {n_bad['failed']} failed.", "", "## Summary", ""]
    detail = []
    for study, axis in axes.items():
        srows = [r for r in rows if r.get("study") == study]
        if axis is None or not srows:
            continue
        res = analyse(srows, axis, s)
        lines.append(f"### {study} (`{axis}`)")
        lines.append("")
        lines += [_sentence(ct, axis, a, s) for ct, a in res.items()]
        lines.append("")
        cts = list(res)
        vals = sorted({v for a in res.values() for v, _, _ in a["table"]})
        detail += [f"### {study}", "", f"`{metric}` (deg) against `{axis}`; `div` = diverged, `fail` = failed, "
                   f"**bold** = above {thr:g} deg.", "",
                   "| " + axis + " | " + " | ".join(cts) + " |", "|---" * (len(cts) + 1) + "|"]
        for v in vals:
            cells = []
            for ct in cts:
                hit = [(st, m) for vv, st, m in res[ct]["table"] if vv == v]
                if not hit:
                    cells.append("")
                    continue
                st, m = hit[0]
                c = {"diverged": "div", "failed": "fail"}.get(st) or _f(m)
                cells.append(f"**{c}**" if st != "complete" or (_num(m) and m > thr) else c)
            detail.append(f"| {_g(v)} | " + " | ".join(cells) + " |")
        detail.append("")
        plot = pathlib.Path(outdir) / "plots" / plot_name(axis)
        if plot.exists():
            detail += [f"![](plots/{plot.name})", ""]
    bad = [r for r in rows if r["status"] != "complete"]
    lines += ["## Per study", ""] + detail
    if bad:
        lines += ["## Runs that did not complete", "", "| study | point | controller | status | t_end (s) | error |",
                  "|---|---|---|---|---|---|"]
        for r in bad:
            lines.append(f"| {r.get('study')} | {int(r['point']) if _num(r.get('point')) else ''} | {r.get('controller_type')} | "
                         f"{r['status']} | {_f(r.get('t_end_s'), 3)} | {(r.get('error') or '').replace('|', '/')} |")
        lines.append("")
    path = pathlib.Path(outdir) / f"{spec.name}.md"
    path.write_text("\n".join(lines) + "\n")
    return path
