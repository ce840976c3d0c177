"""Safe YAML reading, dataclass validation and ``KEY=VALUE`` options: the one style for every file format.

Every leaf of a config dataclass declares its unit and range (or choices) in
the field's metadata; ``build`` checks a plain mapping against it once, at
the boundary, and raises the given error type with one line naming the
dotted field, the value and what is allowed.  Parameter files, scenarios,
their signals and controller settings are all dataclasses built this way;
rules that tie several fields together are checked after ``build``, with
messages of the same shape.  ``parse_key_value`` splits every command-line
``KEY=VALUE`` option (``--set``, ``--map``, ``--units``, ``--tolerance``).
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import pathlib
import types
import typing
from typing import Any

import yaml

from pamtwin.errors import key_name, short, short_repr


def field(unit: str | None = None, *, lo: float | None = None, hi: float | None = None,
          lo_open: bool = False, choices: tuple | None = None, default=dataclasses.MISSING,
          doc: str = "", internal: bool = False, zero_is_off: bool = False):
    """A dataclass field with a unit, a range and a doc string for validation.

    ``internal`` fields are set by the program, never read from a file:
    ``build`` treats them as unknown keys and leaves them at their default.
    ``zero_is_off``: 0 switches a component off, so it is accepted beside a
    stated plausible range (which bounds the value when it is on).
    """
    md = {"unit": unit, "lo": lo, "hi": hi, "lo_open": lo_open, "choices": choices, "doc": doc,
          "internal": internal, "zero_is_off": zero_is_off}
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=md)
    if isinstance(default, (list, dict, tuple)) and not isinstance(default, tuple):
        return dataclasses.field(default_factory=lambda: default, metadata=md)
    return dataclasses.field(default=default, metadata=md)


#: scenario, parameter and sweep files are small; anything larger is not one of them
MAX_YAML_BYTES = 16 * 1024 * 1024
#: the deepest nesting of collections (mappings, lists) a file may have (the project's own: at most 6)
MAX_YAML_DEPTH = 32
#: how much aliases may add to a document, in nodes plus scalar characters: an alias repeats its
#: anchor's whole subtree, so 1 KB of nested aliases ("billion laughs") stands for 1e9 nodes
MAX_ALIAS_EXPANSION = 1_000_000
#: the most digits of a YAML integer (Python's own limit of int() from text)
MAX_INT_DIGITS = 4300


class YamlBoundExceeded(yaml.YAMLError):
    """A document beyond the loader's bounds (nesting, alias expansion), found before it is built."""


class _BoundedLoader(yaml.SafeLoader):
    """The safe loader, bounded by construction: nesting is counted while the nodes are composed
    (before any recursion can run out), and the size the aliases expand the document to is counted
    on the composed graph (each shared node once) before any Python object is built."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent, yaml.ScalarEvent):     # the depth counts collections
            return super().compose_node(parent, index)
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                mark = self.peek_event().start_mark
                raise YamlBoundExceeded(f"nested deeper than {MAX_YAML_DEPTH} levels (line {mark.line + 1}, "
                                        f"column {mark.column + 1}); at most {MAX_YAML_DEPTH} are allowed")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_document(self, node):
        check_alias_expansion(node)
        return super().construct_document(node)

    def construct_yaml_int(self, node):
        digits = sum(c.isdigit() for c in str(node.value))
        if digits > MAX_INT_DIGITS:
            raise yaml.constructor.ConstructorError(
                None, None, f"an integer of {digits} digits; at most {MAX_INT_DIGITS} are allowed", node.start_mark)
        return super().construct_yaml_int(node)


_BoundedLoader.add_constructor("tag:yaml.org,2002:int", _BoundedLoader.construct_yaml_int)


def _children(node) -> list:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [x for pair in node.value for x in pair]
    return []


def _own_size(node) -> int:
    """A node's own share of a document's size: 1, plus its characters for a scalar."""
    return 1 + len(node.value) if isinstance(node, yaml.ScalarNode) else 1


def check_alias_expansion(root) -> None:
    """Refuse a composed document whose aliases, expanded, add more than :data:`MAX_ALIAS_EXPANSION`
    (nodes, plus the characters of scalars) to what the file spells out, or that refers to itself.

    The size of every node with its aliases expanded is counted once per node (an iterative
    depth-first walk of the composed graph), so the check is linear in the file, however large
    the expansion would be.
    """
    size: dict[int, int] = {}
    own = 0
    open_: set[int] = set()
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        kids = _children(node)
        if done:
            open_.discard(key)
            size[key] = _own_size(node) + sum(size[id(c)] for c in kids)
            continue
        if key in size:
            continue
        if key in open_:
            mark = node.start_mark
            raise YamlBoundExceeded(f"an alias refers to a collection that holds it (line {mark.line + 1}): "
                                    f"a recursive document is not allowed")
        open_.add(key)
        own += _own_size(node)
        stack.append((node, True))
        stack.extend((c, False) for c in kids if id(c) not in size)
    extra = size[id(root)] - own
    if extra > MAX_ALIAS_EXPANSION:
        raise YamlBoundExceeded(f"its aliases expand it by {extra:.3g} nodes and characters; at most "
                                f"{MAX_ALIAS_EXPANSION:.0e} are allowed (an alias repeats its anchor's content)")


def safe_load(text: str) -> Any:
    """``yaml.safe_load`` bounded by construction: nesting, alias expansion and integer length
    (:class:`YamlBoundExceeded`, or a ``ConstructorError``, both ``yaml.YAMLError``)."""
    loader = _BoundedLoader(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def decode_text(data: bytes, where: str, expected: str, error: type[Exception]) -> str:
    """``data`` as UTF-8 text, or one line naming ``where``, the first bad byte and what is ``expected``."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{where}: not a UTF-8 text file (byte {exc.start} is 0x{data[exc.start]:02x}); "
                    f"{expected} is expected") from None
    if "\x00" in text:
        raise error(f"{where}: a binary file (NUL byte at {text.index(chr(0))}); {expected} is expected")
    return text


def load_yaml(path: str | pathlib.Path, error: type[Exception]) -> Any:
    """Read a YAML file with the safe loader; any problem becomes ``error`` with one line."""
    p = pathlib.Path(path)
    if p.is_dir():
        raise error(f"{p}: is a folder; a YAML file is expected")
    if not p.is_file():
        raise error(f"{p}: file not found")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise error(f"{p}: cannot be read ({exc.strerror})") from None
    if data[:8] == b"\x89MCAP0\r\n":
        raise error(f"{p}: is an MCAP log; a YAML file is expected")
    if MAX_YAML_BYTES < len(data):
        raise error(f"{p}: {len(data)} bytes; a YAML file of this kind is at most {MAX_YAML_BYTES} bytes")
    text = decode_text(data, str(p), "a YAML file", error)
    try:
        return safe_load(text)
    except YamlBoundExceeded as exc:
        raise error(f"{p}: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise error(f"{p}: malformed YAML{where}: {short(problem, 100)}") from None


def parse_key_value(text: str, what: str, error: type[Exception], form: str = "KEY=VALUE",
                    hint: str = "") -> tuple[str, str]:
    """Split a command-line ``KEY=VALUE`` option at its first ``=``; both sides stripped.

    ``what`` names the option in the one-line error (``--set``), ``form``
    says what is allowed (``COLUMN=UNIT``) and ``hint`` may add an example.

    >>> parse_key_value(" arm.payload_kg = 1", "--set", ValueError)
    ('arm.payload_kg', '1')
    >>> parse_key_value("angle", "--tolerance", ValueError, "SIGNAL=LIMIT")
    Traceback (most recent call last):
    ValueError: --tolerance 'angle': must be SIGNAL=LIMIT
    """
    key, eq, value = text.partition("=")
    if not eq or not key.strip():
        raise error(f"{what} {short_repr(text)}: must be {form}{hint}")
    return key.strip(), value.strip()


def parse_scalar(text: str) -> Any:
    """Parse a ``--set`` value as a YAML scalar or flow sequence, never evaluated as code."""
    try:
        v = safe_load(text) if text.strip() else ""
    except yaml.YAMLError:
        return text
    if isinstance(v, str):
        # YAML 1.1 reads "1e-5" as a string; a float literal is meant
        try:
            return float(v)
        except ValueError:
            return v
    return v


def nearest(name: str, options) -> str:
    m = difflib.get_close_matches(name, list(options), n=1, cutoff=0.5)
    return f"; did you mean '{m[0]}'?" if m else f"; allowed: {', '.join(sorted(options))}"


def _unwrap(raw: Any, where: str, unit: str | None, error, zero_is_off: bool = False) -> Any:
    """Accept ``x`` or ``{value: x, unit: u, source: s}``; check the unit if given."""
    if isinstance(raw, dict) and "value" in raw:
        keys = ["value", "unit", "source", "note", "range"]
        extra = set(raw) - set(keys)
        if extra:
            k = sorted(extra)[0]
            raise error(f"{where}.{key_name(k)}: unknown key{nearest(str(k), keys)}")
        if unit is not None and "unit" in raw and str(raw["unit"]) != unit:
            raise error(f"{where} unit = {short_repr(raw['unit'])}: must be {unit!r}")
        if "range" in raw and not (zero_is_off and raw["value"] == 0):
            check_plausible(raw["value"], raw["range"], where, error)
        return raw["value"]
    return raw


def check_plausible(value: Any, bounds: Any, where: str, error) -> None:
    """A value must lie in the plausible range ``[lo, hi]`` its file states beside it.

    The range is the physical bound of the number (datasheet tolerance, the
    literature's spread), so neither a hand edit nor a fit nor ``--set`` can
    leave it silently.
    """
    if not (isinstance(bounds, (list, tuple)) and len(bounds) == 2
            and all(isinstance(b, (int, float)) and not isinstance(b, bool) for b in bounds) and bounds[0] <= bounds[1]):
        raise error(f"{where}.range = {short_repr(bounds)}: must be [lo, hi], two numbers with lo <= hi")
    if isinstance(value, (int, float)) and not isinstance(value, bool) and not bounds[0] <= value <= bounds[1]:
        raise error(f"{where} = {short_repr(value)}: outside its plausible range [{bounds[0]:g}, {bounds[1]:g}] stated in the file")


def _check_number(v: Any, where: str, md: dict, error, integer: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        kind = "an integer" if integer else "a number"
        raise error(f"{where} = {short_repr(v)}: must be {kind}" + (f" in {md['unit']}" if md.get("unit") else ""))
    if integer and not float(v).is_integer():
        raise error(f"{where} = {short_repr(v)}: must be an integer")
    if not math.isfinite(v):
        raise error(f"{where} = {short_repr(v)}: must be finite")
    lo, hi = md.get("lo"), md.get("hi")
    if lo is not None and (v < lo or (md.get("lo_open") and v == lo)):
        op = ">" if md.get("lo_open") else ">="
        rng = f"{op} {lo:g}" + (f" and <= {hi:g}" if hi is not None else "")
        raise error(f"{where} = {short_repr(v)}: must be {rng}")
    if hi is not None and v > hi:
        raise error(f"{where} = {short_repr(v)}: must be <= {hi:g}" + (f" and >= {lo:g}" if lo is not None else ""))
    return int(v) if integer else float(v)


def build(cls, raw: Any, where: str, error: type[Exception]):
    """Build a frozen dataclass ``cls`` from a mapping, validating every field."""
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        if not where:   # the whole document: said by its type only (it may be another file's text)
            raise error(f"file: holds a {type(raw).__name__}, not a mapping; it must be a mapping of keys to values")
        raise error(f"{where} = {short_repr(raw)}: must be a mapping of keys to values")
    fields = file_fields(cls)
    for k in raw:
        if k not in fields:
            raise error(f"{where + '.' if where else ''}{key_name(k)}: unknown key{nearest(str(k), fields)}")
    hints = typing.get_type_hints(cls)
    out = {}
    for name, f in fields.items():
        path = f"{where}.{name}" if where else name
        if name not in raw:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise error(f"{path}: required key is missing")
            continue
        out[name] = _convert(hints[name], raw[name], path, dict(f.metadata), error)
    return cls(**out)


def file_fields(cls) -> dict[str, dataclasses.Field]:
    """The fields of the config dataclass ``cls`` that a file may set (all but the internal ones)."""
    return {f.name: f for f in dataclasses.fields(cls) if not f.metadata.get("internal")}


def _convert(tp, raw, path, md, error):
    if tp is Any:           # free-form (controller settings, signals): checked by their own build
        return raw
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return build(tp, raw, path, error)
    v = _unwrap(raw, path, md.get("unit"), error, md.get("zero_is_off", False))
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if v is None:
            return None
        return _convert(args[0], v, path, md, error)
    if origin is tuple:
        args = typing.get_args(tp)
        var = args[-1] is Ellipsis
        if v is None and var:
            return ()
        if not isinstance(v, (list, tuple)):
            el = args[0]
            of = (" of mappings with " + ", ".join(file_fields(el)) if dataclasses.is_dataclass(el)
                  else {float: " of numbers", int: " of integers"}.get(el, ""))
            raise error(f"{path} = {short_repr(v)}: must be a list{of}")
        if not var and len(v) != len(args):
            raise error(f"{path} = {short_repr(v)}: must have {len(args)} entries, got {len(v)}")
        return tuple(_convert(args[0] if var else args[i], x, f"{path}[{i}]", {}, error) for i, x in enumerate(v))
    if origin is dict:
        vt = typing.get_args(tp)[1]
        if v is None:
            v = {}
        if not isinstance(v, dict):
            raise error(f"{path} = {short_repr(v)}: must be a mapping")
        return {str(k): _convert(vt, x, f"{path}.{k}", {}, error) for k, x in v.items()}
    if tp is float:
        return _check_number(v, path, md, error)
    if tp is int:
        return _check_number(v, path, md, error, integer=True)
    if tp is bool:
        if not isinstance(v, bool):
            raise error(f"{path} = {short_repr(v)}: must be true or false")
        return v
    if tp is str:
        if not isinstance(v, str):
            raise error(f"{path} = {short_repr(v)}: must be a string")
        if md.get("choices") and v not in md["choices"]:
            raise error(f"{path} = {short_repr(v)}: must be one of {', '.join(md['choices'])}")
        return v
    return v


def set_dotted(raw: dict, key: str, value: Any, error, root_cls=None) -> None:
    """Set ``a.b.c = value`` in a nested mapping, checking names against ``root_cls``."""
    parts = key.split(".")
    cur, cls = raw, root_cls
    dict_value = None     # a mapping's key comes next; then its values' type
    for i, part in enumerate(parts):
        if dict_value is not None:
            cls, dict_value = dict_value, None
        elif cls is not None and dataclasses.is_dataclass(cls):
            names = file_fields(cls)
            if part not in names:
                raise error(f"--set {key}: unknown key '{'.'.join(parts[:i + 1])}'{nearest(part, names)}")
            nxt = typing.get_type_hints(cls)[part]
            if typing.get_origin(nxt) is dict:
                cls, dict_value = None, typing.get_args(nxt)[1]
            else:
                cls = nxt if dataclasses.is_dataclass(nxt) else None
        else:
            cls = None
        if i == len(parts) - 1:
            if isinstance(cur.get(part), dict) and "value" in cur[part]:
                cur[part] = dict(cur[part], value=value)
            else:
                cur[part] = value
        else:
            if not isinstance(cur.get(part), dict):
                cur[part] = {}
            cur = cur[part]


def to_plain(obj) -> Any:
    """A dataclass tree as plain JSON-able values."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {k: to_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v) for v in obj]
    return obj
