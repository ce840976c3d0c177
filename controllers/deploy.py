"""The cascade as a deployable controller: its numbers as data, its step in C99.

:func:`export_cascade` writes, for a :class:`~controllers.cascade.CascadeController`,
everything a real-time target needs to run it at 1 kHz without Python:

``cascade.json``
    every number one control step uses, each as ``{"value": ..., "unit": ...}``
    (:func:`cascade_document`);
``cascade.schema.json``
    the JSON Schema (draft 2020-12) that file follows, written by hand;
``pam_cascade_data.h``
    the same numbers as C constants, printed with ``%.17g`` so that they
    read back to the same doubles (:func:`c_data_header`);
``pam_cascade.h``, ``pam_cascade.c``
    state, reset and step of the cascade in dependency-free C99, the
    arithmetic of the Python runtime operation by operation;
``pam_cascade_replay.c``
    a driver that replays recorded sensor samples through the C step, to
    check a build on its target against the design.

The C files and the schema are kept as real files in the ``deploy`` folder
beside this module (package data) and copied out unchanged.  Every file is
written beside its target under a temporary name and renamed into place, so
a failure never leaves a partly written file under a final name.

The numbers are read from the controller object itself (the gain row ``K``
of eq. (36) and the products ``K F``, ``K G'`` as :class:`~controllers.gpc.GPC`
uses them, the discrete H-infinity matrices of its pressure loops, the
allocator's limits, the nominal polynomials...), so the file describes the
controller that runs, not a re-derivation of it.
"""
from __future__ import annotations

import json
import math
import os
import pathlib
from importlib import resources

import numpy as np

from pamtwin.outputs import write_text

from .cascade import CascadeController
from .errors import config_error

__all__ = ["FORMAT", "FORMAT_VERSION", "TEMPLATE_FILES", "cascade_document", "c_data_header", "template_text",
           "export_cascade"]

FORMAT = "pamtwin-cascade"
FORMAT_VERSION = 1

#: Files copied unchanged from the ``deploy`` folder of this package.
TEMPLATE_FILES = ("cascade.schema.json", "pam_cascade.h", "pam_cascade.c", "pam_cascade_replay.c")


def _q(value, unit: str) -> dict:
    """One quantity: a number, a list of numbers or a matrix, with its unit."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    return {"value": value, "unit": unit}


def _floats(x) -> list:
    return [float(v) for v in np.ravel(np.asarray(x, dtype=float))]


def cascade_document(ctrl: CascadeController) -> dict:
    """The numbers of one step of ``ctrl`` as a JSON-ready document (``cascade.json``).

    Parameters
    ----------
    ctrl : CascadeController
        The controller to deploy (GPC, computed torque, allocation, two
        H-infinity pressure loops, feedback linearization).

    Returns
    -------
    dict
        Sections ``rate_filter``, ``gpc``, ``computed_torque``, ``geometry``,
        ``allocation``, ``pressure_loop``, ``linearization`` (see
        ``cascade.schema.json`` for each entry's meaning and unit).

    Raises
    ------
    ControllerConfigError
        If ``ctrl`` is not a :class:`CascadeController` or a number is not finite.
    """
    if not isinstance(ctrl, CascadeController):
        raise config_error("controller", type(ctrl).__name__, "a CascadeController (GPC cascade)")
    cfg, n = ctrl.config, ctrl.nominal
    gpc, d = ctrl.gpc, ctrl.gpc.design
    rst = d.rst()     # R = K F and S = [1, K G'], the products GPC.reset keeps for its runtime form
    tl = ctrl.torque_loop
    loop, fl, alloc = tl.loop1, tl.fl, tl.allocator
    units = cfg.gpc_error_units
    dvolume = tuple(i * c for i, c in enumerate(n.volume_coeffs))[1:] or (0.0,)
    doc = {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "description": "Cascade controller of the two-muscle PAM arm (Chikh et al., ACC 2010, Fig. 6): GPC -> "
                       "computed torque -> allocation -> two H-infinity pressure loops -> feedback linearization "
                       "and inverse valve. Pressures absolute, SI units.",
        "sample_time_s": _q(float(cfg.sample_time_s), "s"),
        "rate_filter": {
            "cutoff_hz": _q(float(cfg.rate_filter_hz), "Hz"),
            "sample_time_s": _q(float(ctrl.rate_filter.sample_time_s), "s"),
            "a": _q(float(ctrl.rate_filter.a), "-"),
        },
        "gpc": {
            "horizon": _q(int(gpc.horizon), "samples"),
            "lambda": _q(float(d.lam), "-"),
            "error_units": units,
            "scale": _q(float(d.scale), f"{units}/rad"),
            "preview": bool(gpc.preview),
            "K": _q(_floats(d.K), f"(rad/s^2)/{units}"),
            "K_sum": _q(float(np.sum(d.K)), f"(rad/s^2)/{units}"),
            "KF": _q(_floats(rst.R), f"(rad/s^2)/{units}"),
            "KGp": _q(_floats(rst.S[1:]), "-"),
            "v_limit_rad_s2": _q(None if gpc.v_limit_rad_s2 is None else float(gpc.v_limit_rad_s2), "rad/s^2"),
        },
        "computed_torque": {
            "inertia_kg_m2": _q(n.inertia_kg_m2, "kg m^2"),
            "mass_kg": _q(n.mass_kg, "kg"),
            "com_distance_m": _q(n.com_distance_m, "m"),
            "gravity_m_s2": _q(n.gravity_m_s2, "m/s^2"),
        },
        "geometry": {
            "pulley_radius_m": _q(n.pulley_radius_m, "m"),
            "length_at_zero_m": _q(n.length_at_zero_m, "m"),
        },
        "allocation": {
            "pm_pa": _q(float(alloc.pm_pa), "Pa"),
            "p_min_pa": _q(float(alloc.p_min_pa), "Pa"),
            "p_max_pa": _q(float(alloc.p_max_pa), "Pa"),
            "atmospheric_pa": _q(n.atmospheric_pa, "Pa"),
            "supply_pa": _q(n.supply_pa, "Pa"),
            "force_coeffs": _q(list(n.force_coeffs), "N/Pa, s in m"),
        },
        "pressure_loop": {
            "Ad": _q(np.asarray(loop.A, dtype=float), "-"),
            "Bd": _q(np.asarray(loop.B, dtype=float), "state/Pa"),
            "Cd": _q(np.asarray(loop.C, dtype=float), "(Pa/s)/state"),
            "Dd": _q(np.asarray(loop.D, dtype=float), "1/s"),
            "sample_time_s": _q(float(loop.sample_time_s), "s"),
            "feedforward": bool(loop.feedforward),
            "hinf_gamma": _q(float(ctrl.hinf.gamma), "-"),
            "region": ctrl.hinf.region.description if ctrl.hinf.region is not None else "",
        },
        "linearization": {
            "volume_coeffs": _q(list(n.volume_coeffs), "m^3, s in m"),
            "dvolume_coeffs": _q(list(dvolume), "m^2, s in m"),
            "extra_volume_m3": _q(n.extra_volume_m3, "m^3"),
            "gamma": _q(n.gamma, "-"),
            "gas_constant_j_kg_k": _q(n.gas_constant_j_kg_k, "J/(kg K)"),
            "temperature_k": _q(n.temperature_k, "K"),
            "inv_gamma_r_t": _q(1.0 / (n.gamma * n.gas_constant_j_kg_k * n.temperature_k), "kg/J"),
            "valve_phi_coeffs": _q(list(n.valve_phi_coeffs), "kg/s, p in Pa"),
            "valve_psi_coeffs": _q(list(n.valve_psi_coeffs), "kg/(s V), p in Pa"),
            "psi_floor_kg_s_v": _q(float(fl.psi_floor_kg_s_v), "kg/(s V)"),
            "u_min_v": _q(float(fl.u_min_v), "V"),
            "u_max_v": _q(float(fl.u_max_v), "V"),
        },
    }
    if fl.centre_compensation:     # the valve-centre compensation (controllers.linearization)
        doc["linearization"].update(valve_centre_v=_q(float(fl.centre_v), "V"),
                                    valve_curve_opening=_q(list(fl.curve_opening), "-"),
                                    valve_curve_v=_q(list(fl.curve_v), "V"))
    _check_finite(doc, "")
    return doc


def _check_finite(node, path: str) -> None:
    if isinstance(node, dict):
        for k, v in node.items():
            _check_finite(v, f"{path}.{k}" if path else k)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            _check_finite(v, f"{path}[{i}]")
    elif isinstance(node, float) and not math.isfinite(node):
        raise config_error(path, node, "a finite number (the C code and JSON hold finite numbers only)")


# ----------------------------------------------------------------------------- C header of numbers
def _c(x: float) -> str:
    """A C double literal that reads back to ``x`` exactly (``%.17g``, with a point where it has none)."""
    s = "%.17g" % x
    return s if any(ch in s for ch in ".en") else s + ".0"


def _c_array(name: str, values, size: int | None = None) -> str:
    vals = list(values)
    n = len(vals) if size is None else size
    vals = vals + [0.0] * (n - len(vals))
    body = ",\n    ".join(", ".join(_c(v) for v in vals[i:i + 4]) for i in range(0, len(vals), 4))
    return f"static const double {name}[{n}] = {{\n    {body}\n}};"


def c_data_header(doc: dict) -> str:
    """``pam_cascade_data.h``: the numbers of ``doc`` (a :func:`cascade_document`) as C constants.

    The sizes are macros; the constants are defined only where
    ``PAM_CASCADE_DATA_DEFINE`` is set (in ``pam_cascade.c``), so the public
    header can include this file for the sizes of the state.
    """
    g, ct, geo, al, pl, li = (doc[k] for k in ("gpc", "computed_torque", "geometry", "allocation",
                                                "pressure_loop", "linearization"))
    v = lambda q: q["value"]   # noqa: E731
    ad = np.asarray(v(pl["Ad"]), dtype=float)
    bd = np.asarray(v(pl["Bd"]), dtype=float)
    cd = np.asarray(v(pl["Cd"]), dtype=float)
    dd = np.asarray(v(pl["Dd"]), dtype=float)
    nx = ad.shape[0]
    if ad.shape != (nx, nx) or bd.shape != (nx, 1) or cd.shape != (1, nx) or dd.shape != (1, 1):
        raise config_error("pressure_loop", (ad.shape, bd.shape, cd.shape, dd.shape),
                           "a SISO controller: Ad (n, n), Bd (n, 1), Cd (1, n), Dd (1, 1)")
    curve_v = v(li["valve_curve_v"]) if "valve_curve_v" in li else []       # the valve-centre compensation
    curve_x = v(li["valve_curve_opening"]) if curve_v else []
    ndu = len(v(g["KGp"]))
    vlim = v(g["v_limit_rad_s2"])
    sizes = [("PAM_GPC_N", len(v(g["K"]))), ("PAM_GPC_NY", len(v(g["KF"]))), ("PAM_GPC_NDU", ndu),
             ("PAM_GPC_NDU_ALLOC", max(ndu, 1)), ("PAM_HINF_NX", nx),
             ("PAM_FORCE_NC", len(v(al["force_coeffs"]))), ("PAM_VOLUME_NC", len(v(li["volume_coeffs"]))),
             ("PAM_DVOLUME_NC", len(v(li["dvolume_coeffs"]))),
             ("PAM_VALVE_PHI_NC", len(v(li["valve_phi_coeffs"]))),
             ("PAM_VALVE_PSI_NC", len(v(li["valve_psi_coeffs"]))),
             ("PAM_VALVE_CURVE_N", len(curve_v))]
    scalars = [
        ("pam_rate_filter_ts_s", v(doc["rate_filter"]["sample_time_s"]), "s"),
        ("pam_rate_filter_a", v(doc["rate_filter"]["a"]), "-"),
        ("pam_gpc_scale", v(g["scale"]), g["scale"]["unit"]),
        ("pam_gpc_K_sum", v(g["K_sum"]), g["K_sum"]["unit"]),
        ("pam_gpc_v_limit_rad_s2", 0.0 if vlim is None else vlim, "rad/s^2 (used where pam_gpc_v_limit_on)"),
        ("pam_inertia_kg_m2", v(ct["inertia_kg_m2"]), "kg m^2"),
        ("pam_mass_kg", v(ct["mass_kg"]), "kg"),
        ("pam_com_distance_m", v(ct["com_distance_m"]), "m"),
        ("pam_gravity_m_s2", v(ct["gravity_m_s2"]), "m/s^2"),
        ("pam_pulley_radius_m", v(geo["pulley_radius_m"]), "m"),
        ("pam_length_at_zero_m", v(geo["length_at_zero_m"]), "m"),
        ("pam_pm_pa", v(al["pm_pa"]), "Pa"),
        ("pam_p_min_pa", v(al["p_min_pa"]), "Pa"),
        ("pam_p_max_pa", v(al["p_max_pa"]), "Pa"),
        ("pam_atmospheric_pa", v(al["atmospheric_pa"]), "Pa"),
        ("pam_hinf_Dd", float(dd[0, 0]), "1/s"),
        ("pam_hinf_ts_s", v(pl["sample_time_s"]), "s"),
        ("pam_extra_volume_m3", v(li["extra_volume_m3"]), "m^3"),
        ("pam_gamma", v(li["gamma"]), "-"),
        ("pam_inv_gamma_r_t", v(li["inv_gamma_r_t"]), "kg/J"),
        ("pam_psi_floor_kg_s_v", v(li["psi_floor_kg_s_v"]), "kg/(s V)"),
        ("pam_u_min_v", v(li["u_min_v"]), "V"),
        ("pam_u_max_v", v(li["u_max_v"]), "V"),
        ("pam_valve_centre_v", v(li["valve_centre_v"]) if curve_v else 0.0, "V (the curve's closed set-point)"),
    ]
    flags = [("pam_gpc_preview", int(bool(g["preview"]))), ("pam_gpc_v_limit_on", int(vlim is not None)),
             ("pam_hinf_feedforward", int(bool(pl["feedforward"])))]
    arrays = [
        ("pam_gpc_K", v(g["K"]), None, g["K"]["unit"] + ", over w(t+1) .. w(t+N)"),
        ("pam_gpc_KF", v(g["KF"]), None, g["KF"]["unit"] + ", on y(t), y(t-1), ..."),
        ("pam_gpc_KG", v(g["KGp"]), max(ndu, 1), "-, on du(t-1), du(t-2), ..."),
        ("pam_force_coeffs", v(al["force_coeffs"]), None, "N/Pa, ascending powers of s in m"),
        ("pam_hinf_Ad", ad.ravel().tolist(), None, "-, row-major"),
        ("pam_hinf_Bd", bd.ravel().tolist(), None, "state/Pa"),
        ("pam_hinf_Cd", cd.ravel().tolist(), None, "(Pa/s)/state"),
        ("pam_volume_coeffs", v(li["volume_coeffs"]), None, "m^3, ascending powers of s in m"),
        ("pam_dvolume_coeffs", v(li["dvolume_coeffs"]), None, "m^2, ascending powers of s in m"),
        ("pam_valve_phi_coeffs", v(li["valve_phi_coeffs"]), None, "kg/s, ascending powers of p in Pa"),
        ("pam_valve_psi_coeffs", v(li["valve_psi_coeffs"]), None, "kg/(s V), ascending powers of p in Pa"),
        ("pam_valve_curve_x", curve_x or [0.0, 0.0], None,
         "-, the datasheet curve's openings (PAM_VALVE_CURVE_N used; 0: no compensation)"),
        ("pam_valve_curve_v", curve_v or [0.0, 0.0], None,
         "V, the set-point at each opening"),
    ]
    lines = ["/* pam_cascade_data.h - the numbers of the cascade, as in cascade.json (same doubles).",
             " * Generated by `pamtwin synth --export`; do not edit: export again instead. */",
             "#ifndef PAM_CASCADE_DATA_H", "#define PAM_CASCADE_DATA_H", ""]
    lines += [f"#define {name} {val}" for name, val in sizes]
    lines += ["", "#ifdef PAM_CASCADE_DATA_DEFINE", ""]
    lines += [f"static const double {name} = {_c(val)};   /* {unit} */" for name, val, unit in scalars]
    lines += [f"static const int {name} = {val};" for name, val in flags]
    for name, vals, size, unit in arrays:
        lines += ["", f"/* {unit} */", _c_array(name, vals, size)]
    lines += ["", "#endif /* PAM_CASCADE_DATA_DEFINE */", "", "#endif /* PAM_CASCADE_DATA_H */", ""]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- files
def template_text(name: str) -> str:
    """Text of one of :data:`TEMPLATE_FILES` (package data in the ``deploy`` folder)."""
    if name not in TEMPLATE_FILES:
        raise config_error("template", name, f"one of {', '.join(TEMPLATE_FILES)}")
    return resources.files("controllers").joinpath("deploy", name).read_text(encoding="utf-8")


def export_cascade(ctrl: CascadeController, directory: str | os.PathLike) -> list[pathlib.Path]:
    """Write the deployable controller of ``ctrl`` into ``directory`` (which must exist).

    Returns the written paths, in the order ``cascade.json``,
    ``pam_cascade_data.h``, then :data:`TEMPLATE_FILES`.  ``OSError`` from
    the file system propagates; a file already written stays complete.
    """
    directory = pathlib.Path(directory)
    doc = cascade_document(ctrl)
    texts = {"cascade.json": json.dumps(doc, indent=1) + "\n", "pam_cascade_data.h": c_data_header(doc)}
    for name in TEMPLATE_FILES:
        texts[name] = template_text(name)
    written = []
    for name, text in texts.items():
        target = directory / name
        write_text(target, text)
        written.append(target)
    return written
