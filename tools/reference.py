"""The file-format references, generated from the dataclasses the validators use.

Every key of a scenario, of its signals and ``controller:`` section, of a
parameter file and of a sweep file is a field of a config dataclass
(``pamtwin.config.field``: unit, range, choices, default, doc) that
``pamtwin.config.build`` checks.  This script turns those same fields into

- JSON Schema files (draft 2020-12): ``docs/schema/{scenario,controller,params,sweep}.schema.json``;
- the rendered reference page ``docs/reference.md`` (every key, type, unit, default, allowed range).

Usage::

    python tools/reference.py            # (re)write the files
    python tools/reference.py --check    # exit 1 if a file differs from the code (tests/test_docs.py runs this)
    python tools/reference.py --validate scenario my.yaml   # check a file against a schema, errors by key path

The schemas describe what ``build`` checks key by key; the rules that tie
several keys together (a ramp's ``t1_s > t0_s``, a closed-loop scenario
needs a ``reference``, the muscle's length range against the arm's angle
limit...) are checked by the loaders only, with the same one-line errors.
``validate`` below implements the subset of JSON Schema these files use,
so no extra package is needed to check a file.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys
import types
import typing
from typing import Any

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pamtwin.campaigns.spec import SweepFile  # noqa: E402
from pamtwin.config import file_fields, to_plain  # noqa: E402
from pamtwin.params import TestbedParams  # noqa: E402
from pamtwin.run.closed_loop import ControllerSettings  # noqa: E402
from pamtwin.run.scenario import Scenario  # noqa: E402
from pamtwin.run.signals import KINDS  # noqa: E402

DOCS = ROOT / "docs"
SCHEMA_DIR = DOCS / "schema"
PAGE = DOCS / "reference.md"
DIALECT = "https://json-schema.org/draft/2020-12/schema"

#: free-form fields (``Any``) whose content another definition describes
SPECIAL = {("Scenario", "valves"): "valves", ("Scenario", "reference"): "signal",
           ("Scenario", "controller"): "controller"}


# ---- JSON Schema ------------------------------------------------------------------
def signal_schema() -> dict:
    kinds = []
    for name, cls in KINDS.items():
        s = object_schema(cls, wrap=False)
        s["properties"] = {"type": {"const": name}, **s["properties"]}
        s["required"] = ["type", *s.get("required", [])]
        kinds.append(s)
    return {"description": "a number (a constant) or a mapping with 'type'",
            "anyOf": [{"type": "number"}, {"type": "object", "required": ["type"],
                                           "properties": {"type": {"enum": list(KINDS)}}}],
            "oneOf": [{"type": "number"}, *kinds]}


def leaf_schema(tp, md: dict) -> dict:
    """The schema of a value of type ``tp`` with the field metadata ``md`` (unit, range, choices)."""
    if tp is Any:
        return {}
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return object_schema(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return {"anyOf": [leaf_schema(args[0], md), {"type": "null"}]}
    if origin is tuple:
        args = typing.get_args(tp)
        if args[-1] is Ellipsis:
            return {"anyOf": [{"type": "array", "items": leaf_schema(args[0], {})}, {"type": "null"}]}
        return {"type": "array", "prefixItems": [leaf_schema(a, {}) for a in args], "items": False,
                "minItems": len(args), "maxItems": len(args)}
    if origin is dict:
        return {"anyOf": [{"type": "object", "additionalProperties": leaf_schema(typing.get_args(tp)[1], {})},
                          {"type": "null"}]}
    if tp in (float, int):
        s: dict = {"type": "number" if tp is float else "integer"}
        lo, hi = md.get("lo"), md.get("hi")
        if lo is not None:
            s["exclusiveMinimum" if md.get("lo_open") else "minimum"] = lo
        if hi is not None:
            s["maximum"] = hi
        return s
    if tp is bool:
        return {"type": "boolean"}
    if tp is str:
        return {"enum": list(md["choices"])} if md.get("choices") else {"type": "string"}
    return {}


def wrapped(value: dict, unit: str | None) -> dict:
    """A leaf may also be written ``{value: x, unit: u, source: s, note: n, range: [lo, hi]}`` (parameter files do;
    ``range`` is the value's plausible range, which the loader enforces)."""
    props: dict = {"value": value, "unit": {"const": unit} if unit else {"type": "string"},
                   "source": {}, "note": {},
                   "range": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}}
    return {"anyOf": [value, {"type": "object", "properties": props, "required": ["value"],
                              "additionalProperties": False}]}


def object_schema(cls, wrap: bool = True) -> dict:
    hints = typing.get_type_hints(cls)
    props, required = {}, []
    for name, f in file_fields(cls).items():
        md = dict(f.metadata)
        special = SPECIAL.get((cls.__name__, name))
        if special == "signal":
            s = {"anyOf": [{"$ref": "#/$defs/signal"}, {"type": "null"}]}
        elif special == "valves":
            s = {"type": "array", "items": {"$ref": "#/$defs/signal"}}
        elif special == "controller":
            s = {"$ref": "#/$defs/controller"}
        else:
            s = leaf_schema(hints[name], md)
            tp = hints[name]
            if wrap and not dataclasses.is_dataclass(tp) and tp is not Any:
                s = wrapped(s, md.get("unit"))
        if md.get("unit") and md["unit"] != "-":
            s["x-unit"] = md["unit"]
        if md.get("doc"):
            s["description"] = md["doc"]
        if f.default is not dataclasses.MISSING:
            s["default"] = to_plain(f.default)
        elif f.default_factory is not dataclasses.MISSING:
            s["default"] = to_plain(f.default_factory())
        else:
            required.append(name)
        props[name] = s
    out: dict = {"type": "object", "properties": props, "additionalProperties": False}
    if required:
        out["required"] = required
    doc = (cls.__doc__ or "").strip().splitlines()
    if doc and not doc[0].startswith(cls.__name__ + "("):
        out["description"] = doc[0]
    return out


def schemas() -> dict[str, dict]:
    """name -> JSON Schema document."""
    controller = object_schema(ControllerSettings)
    scenario = object_schema(Scenario)
    scenario["$defs"] = {"signal": signal_schema(), "controller": controller}
    out = {
        "scenario": {"$schema": DIALECT, "$id": "pamtwin/scenario.schema.json", "title": "pamtwin scenario",
                     **scenario},
        "controller": {"$schema": DIALECT, "$id": "pamtwin/controller.schema.json",
                       "title": "pamtwin scenario controller section", **controller},
        "params": {"$schema": DIALECT, "$id": "pamtwin/params.schema.json", "title": "pamtwin parameter file",
                   **object_schema(TestbedParams)},
        "sweep": {"$schema": DIALECT, "$id": "pamtwin/sweep.schema.json", "title": "pamtwin sweep file",
                  **object_schema(SweepFile)},
    }
    return out


# ---- a validator of the subset used above ---------------------------------------------
def validate(instance: Any, schema: dict, root: dict | None = None, path: str = "") -> list[str]:
    """Errors of ``instance`` against ``schema``, each ``key.path: what``; empty when valid."""
    root = root or schema
    where = path or "(file)"
    if schema is False:
        return [f"{where}: not allowed"]
    if "$ref" in schema:
        ref = schema["$ref"].removeprefix("#/").split("/")
        target = root
        for part in ref:
            target = target[part]
        return validate(instance, target, root, path)
    errs: list[str] = []
    t = schema.get("type")
    checks = {"object": lambda v: isinstance(v, dict), "array": lambda v: isinstance(v, list),
              "string": lambda v: isinstance(v, str), "boolean": lambda v: isinstance(v, bool),
              "null": lambda v: v is None,
              "number": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
              "integer": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and float(v).is_integer()}
    if t is not None and not checks[t](instance):
        return [f"{where} = {instance!r}: must be of type {t}"]
    if "const" in schema and instance != schema["const"]:
        return [f"{where} = {instance!r}: must be {schema['const']!r}"]
    if "enum" in schema and instance not in schema["enum"]:
        return [f"{where} = {instance!r}: must be one of {', '.join(map(str, schema['enum']))}"]
    if isinstance(instance, (int, float)) and not isinstance(instance, bool):
        if "minimum" in schema and instance < schema["minimum"]:
            errs.append(f"{where} = {instance!r}: must be >= {schema['minimum']}")
        if "exclusiveMinimum" in schema and instance <= schema["exclusiveMinimum"]:
            errs.append(f"{where} = {instance!r}: must be > {schema['exclusiveMinimum']}")
        if "maximum" in schema and instance > schema["maximum"]:
            errs.append(f"{where} = {instance!r}: must be <= {schema['maximum']}")
    if isinstance(instance, dict):
        props = schema.get("properties", {})
        for k in schema.get("required", []):
            if k not in instance:
                errs.append(f"{path + '.' if path else ''}{k}: required key is missing")
        for k, v in instance.items():
            sub = f"{path}.{k}" if path else str(k)
            if k in props:
                errs += validate(v, props[k], root, sub)
            elif "additionalProperties" in schema:
                ap = schema["additionalProperties"]
                errs += [f"{sub}: unknown key"] if ap is False else validate(v, ap, root, sub)
    if isinstance(instance, list):
        n = len(instance)
        if "minItems" in schema and n < schema["minItems"] or "maxItems" in schema and n > schema["maxItems"]:
            errs.append(f"{where} = {instance!r}: must have {schema.get('minItems')} entries")
        pre = schema.get("prefixItems", [])
        for i, v in enumerate(instance):
            s = pre[i] if i < len(pre) else schema.get("items", {})
            errs += validate(v, s, root, f"{path}[{i}]")
    if "anyOf" in schema:
        results = [validate(instance, s, root, path) for s in schema["anyOf"]]
        if all(results):
            errs += min(results, key=len)
    if "oneOf" in schema:
        alts = schema["oneOf"]
        results = [validate(instance, s, root, path) for s in alts]
        ok = sum(1 for r in results if not r)
        if ok == 0:
            # a mapping with a 'type' is judged by the alternative of that type (a signal's keys, not "a number")
            typed = [r for s, r in zip(alts, results) if isinstance(instance, dict)
                     and s.get("properties", {}).get("type", {}).get("const", object()) == instance.get("type")]
            errs += typed[0] if typed else min(results, key=len)
        elif ok > 1:
            errs.append(f"{where}: matches {ok} alternatives")
    return errs


# ---- the rendered page ------------------------------------------------------------------
def core(s: dict) -> dict:
    """``s`` without the ``{value, unit, source}`` wrapper and the ``null`` alternative (shown as the default)."""
    while "anyOf" in s:
        alts = [x for x in s["anyOf"] if x.get("type") != "null" and not (
            x.get("type") == "object" and "value" in x.get("properties", {}))]
        if len(alts) != 1:
            break
        s = alts[0]
    return s


def type_text(s: dict) -> str:
    s = core(s)
    if "$ref" in s:
        return s["$ref"].rsplit("/", 1)[-1]
    if "anyOf" in s:
        return " or ".join(type_text(x) for x in s["anyOf"])
    if "enum" in s:
        return "one of " + ", ".join(f"`{v}`" for v in s["enum"])
    t = s.get("type")
    if t == "array":
        if "prefixItems" in s:
            return f"list of {len(s['prefixItems'])} {type_text(s['prefixItems'][0])}s"
        inner = type_text(s.get("items", {}))
        return "list of mappings (below)" if inner == "mapping (below)" else f"list of {inner}s"
    if t == "object":
        if "properties" in s:
            return "mapping (below)"
        if isinstance(s.get("additionalProperties"), dict):
            inner = core(s["additionalProperties"])
            if "properties" in inner:
                return "mapping of names to mappings (below)"
            return "mapping" if not inner else f"mapping of names to {type_text(inner)}s"
        return "mapping"
    return {"number": "number", "integer": "integer", "boolean": "true/false", "string": "string"}.get(t, "any")


def range_text(s: dict) -> str:
    s = core(s)
    lo = s.get("minimum", s.get("exclusiveMinimum"))
    op = ">=" if "minimum" in s else ">"
    hi = s.get("maximum")
    if lo is not None and hi is not None:
        return f"{op} {lo:g}, <= {hi:g}"
    if lo is not None:
        return f"{op} {lo:g}"
    if hi is not None:
        return f"<= {hi:g}"
    return ""


def default_text(s: dict) -> str:
    if "default" not in s:
        return "**required**"
    d = s["default"]
    if d is None:
        return "none"
    return f"`{json.dumps(d)}`"


def nested(s: dict, key: str) -> tuple[str, dict] | None:
    """The mapping (with properties) inside ``s``, with its key path, for a table of its own."""
    s = core(s)
    if s.get("type") == "object" and "properties" in s:
        return key, s
    if s.get("type") == "array":
        n = nested(s.get("items") or {}, key + "[i]")
        return n
    if s.get("type") == "object" and isinstance(s.get("additionalProperties"), dict):
        return nested(s["additionalProperties"], key + ".NAME")
    return None


def table(obj: dict, title: str, lines: list[str], description: str | None = None) -> None:
    lines += [f"### `{title}`", ""]
    text = obj.get("description") if description is None else description
    if text:
        lines += [text, ""]
    lines += ["| key | type | unit | default | allowed | meaning |", "| --- | --- | --- | --- | --- | --- |"]
    subs = []
    for k, s in obj["properties"].items():
        lines.append(f"| `{k}` | {type_text(s)} | {s.get('x-unit', '')} | {default_text(s)} | "
                     f"{range_text(s)} | {s.get('description', '')} |")
        if "$ref" not in core(s):
            n = nested(s, f"{title}.{k}")
            if n is not None:
                subs.append(n)
    lines.append("")
    for key, n in subs:
        table(n, key, lines)


def page(sch: dict[str, dict]) -> str:
    lines = ["# File formats: the reference", "",
             "<!-- generated by tools/reference.py from the dataclasses the validators use; do not edit: run",
             "     `python tools/reference.py` after changing a field (tests/test_docs.py fails while this page",
             "     or docs/schema/*.json differ from the code) -->", "",
             "Every key below is checked when the file is loaded; a wrong key or value stops with one line",
             "naming the key path, the value and what is allowed (exit status 2). The same definitions are",
             "written as JSON Schema (draft 2020-12) in [`docs/schema/`](schema/), for editors and for other",
             "tools: `scenario.schema.json`, `controller.schema.json`, `params.schema.json`, `sweep.schema.json`;",
             "`python tools/reference.py --validate scenario my.yaml` checks a file against one without",
             "running it. Rules that tie several keys together (a ramp's `t1_s > t0_s`, a closed-loop scenario",
             "needs a `reference`, the muscle's length range against the arm's angle limit) are checked by the",
             "loaders only.", "",
             "Units: scenarios speak the bench's units (degrees, bar **gauge**); parameter files are SI with",
             "**absolute** pressures; see [Units and signs](conventions.md). A parameter-file value may be",
             "written plain or as `{value: x, unit: u, source: s}`: a given `unit` must be the one listed here.",
             "", "## Scenario", ""]
    sc = sch["scenario"]
    table(sc, "scenario", lines, "A scenario file (YAML), or a bundled name (`pamtwin scenarios`).")
    lines += ["## Signals", "",
              "A valve program (`valves[i]`, volts) or an angle reference (`reference`, degrees) is a number",
              "(a constant) or a mapping with `type` and the keys of that type:", ""]
    for alt in sc["$defs"]["signal"]["oneOf"][1:]:
        name = alt["properties"]["type"]["const"]
        alt = dict(alt, properties={k: v for k, v in alt["properties"].items() if k != "type"})
        table(alt, f"type: {name}", lines)
    lines += ["## Controller settings", "",
              "The scenario's `controller:` section (closed loop). `type: python` runs a plug-in",
              "(see [Your own controller](controllers.md#your-own-controller)).", ""]
    table(sch["controller"], "controller", lines, "")
    lines += ["## Parameter file", "",
              "`models/testbed/params/bench.yaml` is the default; `--params FILE`, a scenario's `params_file` or",
              "`controller.nominal_params_file` name another of the same layout. Every section is required.", ""]
    table(sch["params"], "params", lines, "")
    lines += ["## Sweep file", "", "See [campaigns](campaigns.md) for what each key does.", ""]
    table(sch["sweep"], "sweep", lines, "")
    return "\n".join(lines).rstrip() + "\n"


def outputs() -> dict[pathlib.Path, str]:
    sch = schemas()
    out = {SCHEMA_DIR / f"{name}.schema.json": json.dumps(s, indent=2) + "\n" for name, s in sch.items()}
    out[PAGE] = page(sch)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if a generated file differs from the code")
    ap.add_argument("--validate", nargs=2, metavar=("SCHEMA", "FILE"), help="check a YAML file against a schema")
    a = ap.parse_args(argv)
    if a.validate:
        import yaml
        name, path = a.validate
        errs = validate(yaml.safe_load(pathlib.Path(path).read_text()), schemas()[name])
        for e in errs:
            print(f"{path}: {e}")
        return 1 if errs else 0
    stale = []
    for path, text in outputs().items():
        if not path.exists() or path.read_text() != text:
            stale.append(path)
            if not a.check:
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(text)
    if a.check and stale:
        print("out of date with the code: " + ", ".join(str(p.relative_to(ROOT)) for p in stale)
              + "; run python tools/reference.py")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
