"""The run-log contract: topic, schema, fields with their units, and the rules that fill a sample.

Documented in ``docs/log-format.md``.  In short: topic ``/pam/sample``, JSON
messages (jsonschema schema ``pamtwin.Sample``), one per control period,
``log_time`` = time in ns since the start; a metadata record ``pamtwin``
with ``source``, ``scenario``, ``params`` and ``version``; a
``pamtwin.status`` record when the file is finalized.

Fill rules (what a field means where a source lacks it)
    A reference the source does not have equals the measured signal
    (``angle_ref_rad = angle_rad``, ``p1_ref_pa = p1_pa``, ``p2_ref_pa =
    p2_pa``): :data:`REFERENCE_OF`, :func:`fill_references`.  Any other
    required field it lacks is NaN (JSON ``null``, which the schema allows),
    which readers treat as absent: :func:`fill_required`.
"""
from __future__ import annotations

from typing import MutableMapping

import numpy as np

SAMPLE_TOPIC = "/pam/sample"
SAMPLE_SCHEMA_NAME = "pamtwin.Sample"
METADATA_NAME = "pamtwin"
STATUS_NAME = "pamtwin.status"

#: Required fields of ``/pam/sample``: name -> (unit, description).
SAMPLE_FIELDS: dict[str, tuple[str, str]] = {
    "t_s": ("s", "time since the start of the run"),
    "angle_rad": ("rad", "arm angle, positive lifts the tip; 0 = horizontal"),
    "velocity_rad_s": ("rad/s", "arm angular velocity"),
    "angle_ref_rad": ("rad", "angle reference; equals angle_rad where there is none"),
    "p1_pa": ("Pa", "absolute pressure of muscle 1 (shortens as the angle grows)"),
    "p2_pa": ("Pa", "absolute pressure of muscle 2"),
    "p1_ref_pa": ("Pa", "pressure reference of muscle 1 (equals p1_pa where there is none)"),
    "p2_ref_pa": ("Pa", "pressure reference of muscle 2 (equals p2_pa where there is none)"),
    "u1_v": ("V", "valve 1 command, 0-10 V, 5 V closed"),
    "u2_v": ("V", "valve 2 command"),
    "f1_n": ("N", "tension of muscle 1"),
    "f2_n": ("N", "tension of muscle 2"),
    "payload_kg": ("kg", "payload mass at the arm tip (0 = none)"),
}
#: Optional fields a log may carry; readers treat them as absent when missing.
OPTIONAL_FIELDS: dict[str, tuple[str, str]] = {
    "s1_m": ("m", "length of muscle 1"),
    "s2_m": ("m", "length of muscle 2"),
    "tau_ref_nm": ("N m", "torque reference of the cascade"),
    "tau_ext_nm": ("N m", "external torque applied to the joint"),
    "gap": ("1", "1 where a hardware import filled the sample across a gap or a missing cell (tools leave it out)"),
}
#: Every contract field in the contract's order (required first).
ALL_FIELDS: tuple[str, ...] = tuple(SAMPLE_FIELDS) + tuple(k for k in OPTIONAL_FIELDS if k not in SAMPLE_FIELDS)
#: reference field -> the measured field it equals where a source has no reference
REFERENCE_OF: dict[str, str] = {"angle_ref_rad": "angle_rad", "p1_ref_pa": "p1_pa", "p2_ref_pa": "p2_pa"}
#: Commands, references and the payload: piecewise constant over a sample period (a sample holds the
#: commands applied over ``[t, t + dt)``), so resampled by holding the previous sample; the
#: measured signals are interpolated linearly.
HOLD_FIELDS: tuple[str, ...] = ("u1_v", "u2_v", "angle_ref_rad", "p1_ref_pa", "p2_ref_pa", "tau_ref_nm", "payload_kg")


def sample_schema() -> dict:
    """The JSON Schema of ``/pam/sample`` messages (required and optional fields with units)."""
    # null is an absent value (NaN): a hardware import without a column, prescribed pressures without valves
    props = {k: {"type": ["number", "null"], "description": f"{d} ({u}); null = absent"}
             for k, (u, d) in {**SAMPLE_FIELDS, **OPTIONAL_FIELDS}.items()}
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": SAMPLE_SCHEMA_NAME,
            "type": "object", "properties": props, "required": list(SAMPLE_FIELDS)}


def object_schema(title: str, fields) -> dict:
    """The JSON Schema of a message of ``fields`` (name -> (unit, description)), every one a number or null,
    every one required: the project's own topics beside ``/pam/sample``."""
    props = {k: {"type": ["number", "null"], "description": f"{d} ({u})"} for k, (u, d) in fields.items()}
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title, "type": "object",
            "properties": props, "required": list(fields)}


def field_unit(name: str) -> str:
    """The SI unit of a contract field (``"1"`` for names outside the contract)."""
    return (SAMPLE_FIELDS.get(name) or OPTIONAL_FIELDS.get(name) or ("1", ""))[0]


def fill_references(signals: MutableMapping[str, np.ndarray]) -> MutableMapping[str, np.ndarray]:
    """Add each reference ``signals`` lacks as a copy of its measured signal (in place; returned)."""
    for ref, src in REFERENCE_OF.items():
        if ref not in signals and src in signals:
            signals[ref] = np.asarray(signals[src], float).copy()
    return signals


def fill_required(signals: MutableMapping[str, np.ndarray], n: int) -> list[str]:
    """Add every required field ``signals`` still lacks as ``n`` NaN (absent); returns their names."""
    missing = [f for f in SAMPLE_FIELDS if f not in signals]
    for f in missing:
        signals[f] = np.full(n, np.nan)
    return missing


def has_reference(reference: np.ndarray, measured: np.ndarray) -> bool:
    """Whether a log carries a real reference: one that is not, by the fill rule, the measured signal."""
    return not np.array_equal(reference, measured)


def contract_order(keys) -> list[str]:
    """``keys`` with the contract's fields first, in the contract's order, then the others as given."""
    keys = list(keys)
    return [k for k in ALL_FIELDS if k in keys] + [k for k in keys if k not in ALL_FIELDS]

