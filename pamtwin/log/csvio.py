"""Hardware recordings in and out of the run-log contract: CSV import and export.

``import_csv(path, mapping, units, out)`` turns a CSV recording into an MCAP
run log (``docs/log-format.md``) with metadata ``source = hardware``;
``export_csv(log, out)`` writes any run log as CSV (SI units, one column per
field, header = field names), which ``import_csv`` reads back with no
mapping at all.  The policy (units, time base, resampling, gaps, missing
fields) is documented in ``docs/hardware-data.md``; in short:

* **Columns.**  ``mapping`` is ``{column: field}``; a column is a header
  name, or a 1-based column number for files without a header row (a file
  has a header when a cell of its first row is not a number).  ``-field``
  flips the sign.  Columns whose header is exactly a contract field are
  mapped to it unless ``mapping`` maps something else there.  The file is
  read with the standard library's :mod:`csv`: the delimiter (``,`` ``;``
  tab or white space) is sniffed from the first lines, cells may be quoted
  (``"t_s","angle_rad"``, as ``csv.writer`` quotes them), a byte-order
  mark and CRLF line ends are accepted.  On the command line (``--map``,
  ``--units``: :func:`split_pairs`) a column name holding a comma is
  quoted, ``"Druck, Kammer 1"=p1_pa``, and the field or unit is what
  follows the last ``=``.
* **Units** (``units = {column: unit}``; default: the field's SI unit, with
  pressures *absolute* Pa): see :data:`UNITS`.  Pressure units without
  ``_abs`` are **gauge** (``bar``, ``kPa``, ``Pa``, ``psi``, ``MPa``,
  ``mbar``); ``bar_abs`` etc. are absolute.  Gauge values get
  ``gas.atmospheric_pa`` of the parameter file added.  Angles: ``rad``,
  ``deg``, ``mrad`` or an arc length at a radius, ``m@R`` / ``mm@R``
  (angle = x / R, R in m); angular velocity likewise (``m/s@R``); torques
  ``Nm`` or a force at a radius ``N@R`` (torque = F R).
* **Cells.**  Empty, ``nan`` or ``NA`` cells are *missing* (filled by linear
  interpolation and flagged as a gap); any other non-number is an error
  naming the row and the column.  A number with several ``.`` (LabVIEW's
  ``1.003.000`` = 1003.000) is read with every ``.`` but the last dropped.
* **Time base.**  Time must be finite and strictly increasing (else an error
  naming the row); it is shifted to start at 0.  If every sample period is
  within 5 % of the median period the samples are kept as they are;
  otherwise the recording is resampled onto a uniform grid at the median
  period (``dt`` overrides): linear interpolation for measured signals,
  previous-sample hold for commands and references (``u*``, ``*_ref*``).
  A period longer than ``gap_factor`` (3) times the median is a *gap*: grid
  samples inside it are interpolated across (``gap_policy="interpolate"``)
  or NaN (``"nan"``), and flagged ``gap = 1``; tools leave flagged samples
  out of comparisons and fits.
* **Missing fields.**  ``angle_ref_rad`` = ``angle_rad`` and
  ``p1_ref_pa``/``p2_ref_pa`` = ``p1_pa``/``p2_pa`` where absent (the
  contract's rule); any other missing field is NaN (JSON ``null``), which
  readers treat as absent.  ``constants = {field: value}`` sets a field to a
  constant (SI), e.g. ``payload_kg = 0``.
"""
from __future__ import annotations

import codecs
import csv
import dataclasses
import io
import math
import pathlib
from typing import Any, Mapping, Sequence

import numpy as np

from pamtwin.config import nearest, parse_key_value
from pamtwin.errors import PamtwinError, key_name, short, short_repr
from pamtwin.log.contract import ALL_FIELDS, HOLD_FIELDS, contract_order, field_unit, fill_references, fill_required
from pamtwin.log.reader import RunLog, read_log
from pamtwin.log.signals import resample
from pamtwin.log.writer import write_log
from pamtwin.outputs import atomic_output, check_csv_output
from pamtwin.params import TestbedParams, load_params
from pamtwin.units import BAR_PA


class HardwareImportError(PamtwinError, ValueError):
    """A recording cannot be imported (one line naming the row and column)."""


PSI_PA = 6894.757293168361
#: field -> kind of quantity
FIELD_KINDS: dict[str, str] = {
    "t_s": "time", "angle_rad": "angle", "angle_ref_rad": "angle", "velocity_rad_s": "angular velocity",
    "p1_pa": "pressure", "p2_pa": "pressure", "p1_ref_pa": "pressure", "p2_ref_pa": "pressure",
    "u1_v": "voltage", "u2_v": "voltage", "f1_n": "force", "f2_n": "force", "payload_kg": "mass",
    "s1_m": "length", "s2_m": "length", "tau_ref_nm": "torque", "tau_ext_nm": "torque", "gap": "flag",
}
#: unit name -> (kind, factor to SI, absolute?) ; pressures: absolute? False = gauge
_PRESSURE = {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "bar": BAR_PA, "mbar": 1e2, "psi": PSI_PA}
UNITS: dict[str, tuple[str, float]] = {
    "s": ("time", 1.0), "ms": ("time", 1e-3), "us": ("time", 1e-6), "ns": ("time", 1e-9), "min": ("time", 60.0),
    "rad": ("angle", 1.0), "deg": ("angle", math.pi / 180), "mrad": ("angle", 1e-3),
    "rad/s": ("angular velocity", 1.0), "deg/s": ("angular velocity", math.pi / 180),
    "rpm": ("angular velocity", 2 * math.pi / 60),
    "V": ("voltage", 1.0), "mV": ("voltage", 1e-3),
    "N": ("force", 1.0), "kN": ("force", 1e3),
    "kg": ("mass", 1.0), "g": ("mass", 1e-3),
    "m": ("length", 1.0), "mm": ("length", 1e-3), "cm": ("length", 1e-2),
    "Nm": ("torque", 1.0), "N m": ("torque", 1.0), "N*m": ("torque", 1.0), "Ncm": ("torque", 1e-2),
    "1": ("flag", 1.0), "-": ("flag", 1.0),
}
for _u, _f in _PRESSURE.items():
    UNITS[_u] = ("pressure gauge", _f)
    UNITS[_u + "_g"] = ("pressure gauge", _f)
    UNITS[_u + "_abs"] = ("pressure", _f)
#: units taking a radius: NAME@R (R in m): kind -> {name: factor of the numerator to SI}
_AT_RADIUS = {"angle": {"m": 1.0, "mm": 1e-3}, "angular velocity": {"m/s": 1.0, "mm/s": 1e-3},
              "torque": {"N": 1.0, "kN": 1e3}}
REGULAR_TOLERANCE = 0.05


def unit_factor(unit: str, field: str, atmospheric_pa: float, where: str) -> tuple[float, float]:
    """``(scale, offset)`` such that ``SI = scale * x + offset`` for ``unit`` on ``field``."""
    kind = FIELD_KINDS[field]
    u = unit.strip()
    if "@" in u:
        name, _, r = u.partition("@")
        table = _AT_RADIUS.get(kind, {})
        try:
            radius = float(r)
        except ValueError:
            radius = math.nan
        if name.strip() not in table or not (radius > 0 and math.isfinite(radius)):
            raise HardwareImportError(f"{where}: unit {unit!r} is not a {kind} unit; "
                               f"allowed: {_allowed(kind)}")
        f = table[name.strip()]
        return (f * radius, 0.0) if kind == "torque" else (f / radius, 0.0)
    if u not in UNITS:
        raise HardwareImportError(f"{where}: unknown unit {unit!r} for {field} ({kind}); allowed: {_allowed(kind)}")
    k, f = UNITS[u]
    if kind == "pressure":
        if k == "pressure gauge":
            return f, atmospheric_pa
        if k == "pressure":
            return f, 0.0
    elif k == kind:
        return f, 0.0
    raise HardwareImportError(f"{where}: unit {unit!r} is a {k} unit, but {field} is a {kind}; allowed: {_allowed(kind)}")


def _allowed(kind: str) -> str:
    names = [u for u, (k, _) in UNITS.items() if k == kind or (kind == "pressure" and k.startswith("pressure"))]
    names += [f"{n}@R" for n in _AT_RADIUS.get(kind, {})]
    return ", ".join(names)


# ---- CSV reading ------------------------------------------------------------------
_MISSING = {"", "nan", "NaN", "NAN", "NA", "N/A", "null", "None"}
#: The delimiters a recording may use; ``" "`` stands for white space (runs of spaces or tabs are one delimiter).
DELIMITERS = (",", ";", "\t", " ")
_SNIFF_LINES = 64          # the first data lines the dialect is guessed from
_SNIFF_CHARS = 64 * 1024


def _number(cell: str) -> float:
    """A cell as a float; NaN for a missing cell; ValueError for text."""
    if cell in _MISSING:
        return math.nan
    try:
        return float(cell)
    except ValueError:
        if cell.count(".") > 1:
            head, _, tail = cell.rpartition(".")
            return float(head.replace(".", "") + "." + tail)
        raise


def _is_number(cell: str) -> bool:
    try:
        _number(cell)
    except ValueError:
        return False
    return True


def _reader(lines, delimiter: str):
    """``csv.reader`` over ``lines`` with ``delimiter`` (``" "``: white space), double-quote quoting."""
    if delimiter == " ":   # white space: tabs as spaces, no leading/trailing blank, runs of blanks are one
        lines = (ln.replace("\t", " ").strip() + "\n" for ln in lines)
    return csv.reader(lines, delimiter=delimiter, quotechar='"', doublequote=True, skipinitialspace=True,
                      strict=False)


def _widths(lines: Sequence[str], delimiter: str) -> list[int]:
    try:
        return [len(r) for r in _reader(lines, delimiter) if r and not (len(r) == 1 and not r[0].strip())]
    except csv.Error:
        return []


def sniff_delimiter(lines: Sequence[str]) -> str:
    """The delimiter of a recording from its first data lines: one of :data:`DELIMITERS`.

    :class:`csv.Sniffer` proposes one; the choice is the delimiter that splits the
    first line into more than one cell and the most of the sample lines into as
    many (the Sniffer's proposal first, then ``,`` ``;`` tab, white space last).
    """
    sample = "".join(lines)[:_SNIFF_CHARS]
    try:
        proposed = csv.Sniffer().sniff(sample, delimiters="".join(DELIMITERS)).delimiter
    except csv.Error:      # the Sniffer found no delimiter it is sure of
        proposed = None
    order = [d for d in ([proposed] if proposed in DELIMITERS[:3] else []) + list(DELIMITERS[:3])]
    order = list(dict.fromkeys(order)) + [" "]
    best, best_score = ",", -1
    for d in order:
        w = _widths(lines, d)
        if not w or w[0] < 2:
            continue
        score = sum(x == w[0] for x in w)
        if score > best_score:
            best, best_score = d, score
        if score == len(w):   # every sample line as wide as the first: this one
            return d
    return best


def _decode(path: pathlib.Path) -> str:
    data = path.read_bytes()
    if data[:2] in (codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE):
        enc = "utf-16"
    else:
        enc = "utf-8-sig"             # a UTF-8 byte-order mark (Excel's "CSV UTF-8") is dropped
    try:
        return data.decode(enc, errors="strict")
    except UnicodeDecodeError as exc:
        raise HardwareImportError(f"{path.name}: not a text file ({exc.reason} at byte {exc.start})") from None


@dataclasses.dataclass
class Table:
    """Columns of a CSV file: ``names`` (header or "1".."N"), ``rows`` (text cells), ``line_no`` per row."""
    path: pathlib.Path
    names: list[str]
    has_header: bool
    rows: list[list[str]]
    line_no: list[int]
    delimiter: str = ","

    def column(self, name: str) -> tuple[int, str]:
        name = name.strip()
        if name in self.names:
            return self.names.index(name), name
        if not self.has_header and name.isdigit() and 1 <= int(name) <= len(self.names):
            return int(name) - 1, name
        hint = (_show_columns(self.names) if self.has_header
                else f"1..{len(self.names)} (the file has no header row)")
        raise HardwareImportError(f"{self.path.name}: no column {short_repr(name)}; columns: {hint}")

    def numbers(self, idx: int, label: str) -> np.ndarray:
        out = np.empty(len(self.rows))
        for r, row in enumerate(self.rows):
            try:
                out[r] = _number(row[idx])
            except ValueError:
                raise HardwareImportError(f"{self.path.name}: row {self.line_no[r]}, column {short_repr(label)}: "
                                          f"{_show_cell(row[idx])} is not a number") from None
        return out


def _show_cell(text: str) -> str:
    """A cell as a message may quote it: a short plain word, else its length only (no file's content echoed)."""
    shown = key_name(text, 40, "cell")
    return shown if shown.startswith("<") else repr(shown)


def _show_columns(names) -> str:
    """A header's columns as a message lists them: each as ``--map`` takes it, where it is a plain name
    (:func:`pamtwin.errors.key_name`; a quoted one where it holds a comma, ``=`` or a quote), at most 12."""
    def one(n: str) -> str:
        bare = n.replace(",", "").replace("=", "").replace('"', "")
        return _show_column(n) if key_name(bare) == bare else key_name(n, what="column")
    shown = [one(n) for n in names[:12]]
    return ", ".join(shown) + (f", ... ({len(names)} in all)" if len(names) > 12 else "")


def _show_column(name: str) -> str:
    """A column name as ``--map`` takes it: quoted (``"a, b"``) where it holds a comma, ``=`` or a quote."""
    return '"' + name.replace('"', '""') + '"' if any(c in name for c in ',="') or not name else name


def read_table(path: str | pathlib.Path) -> Table:
    """Read a delimited text file with the standard library's :mod:`csv`.

    The delimiter (``,`` ``;`` tab or white space) is sniffed from the first
    data lines (:func:`sniff_delimiter`); cells may be quoted with ``"``
    (a ``"`` inside doubled, a delimiter or a line end inside kept), as
    ``csv.writer`` writes them; a UTF-8 (or UTF-16) byte-order mark, CRLF or
    CR line ends, blank lines and ``#`` comment lines are accepted.  The
    header row is optional: a file has one when a cell of its first row is
    not a number.  Cells are stripped of surrounding blanks.
    """
    path = pathlib.Path(path)
    if not path.is_file():
        raise HardwareImportError(f"{path}: file not found")
    text = _decode(path)
    # physical lines with their ends (CRLF, LF or CR), numbered from 1; '#' comment lines left out
    lines = [(i + 1, ln) for i, ln in enumerate(io.StringIO(text, newline=""))
             if not ln.lstrip().startswith("#")]
    sample = [ln for _, ln in lines if ln.strip()][:_SNIFF_LINES]
    if not sample:
        raise HardwareImportError(f"{path.name}: no data rows")
    delimiter = sniff_delimiter(sample)
    pos = 0

    def feed():
        nonlocal pos
        while pos < len(lines):
            ln = lines[pos][1]
            pos += 1
            yield ln
    reader = _reader(feed(), delimiter)
    rows, nos = [], []
    while True:
        first_no = lines[pos][0] if pos < len(lines) else 0
        try:
            row = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:
            raise HardwareImportError(f"{path.name}: row {first_no}: {exc}") from None
        if not row or (len(row) == 1 and not row[0].strip()):   # a blank line
            continue
        rows.append([c.strip() for c in row])
        nos.append(first_no)
    first = rows[0]
    has_header = not all(_is_number(c) for c in first)
    names = first if has_header else [str(i + 1) for i in range(len(first))]
    if has_header:
        rows, nos = rows[1:], nos[1:]
    if not rows:
        raise HardwareImportError(f"{path.name}: a header but no data rows")
    n = len(names)
    for cells, no in zip(rows, nos):
        if len(cells) != n:
            raise HardwareImportError(f"{path.name}: row {no} has {len(cells)} cells, the "
                                      f"{'header' if has_header else 'first row'} has {n}")
    return Table(path, names, has_header, rows, nos, delimiter)


# ---- import -----------------------------------------------------------------------
@dataclasses.dataclass
class ImportResult:
    path: pathlib.Path | None
    signals: dict[str, np.ndarray]
    info: dict


def _resolve_mapping(table: Table, mapping: Mapping[str, str] | None) -> dict[str, tuple[str, float]]:
    """``{field: (column, sign)}``."""
    out: dict[str, tuple[str, float]] = {}
    for col, fld in (mapping or {}).items():
        col, fld = str(col).strip(), str(fld).strip()
        sign = 1.0
        if fld.startswith("-"):
            sign, fld = -1.0, fld[1:]
        if fld not in FIELD_KINDS:
            raise HardwareImportError(f"--map {_show_column(col)}={fld}: unknown field {fld!r}"
                                      f"{nearest(fld, FIELD_KINDS)}")
        if fld in out:
            raise HardwareImportError(f"--map {_show_column(col)}={fld}: field {fld} is already mapped from column "
                                      f"{out[fld][0]!r}")
        table.column(col)
        out[fld] = (col, sign)
    if table.has_header:
        used = {c for c, _ in out.values()}
        for name in table.names:
            if name in FIELD_KINDS and name not in out and name not in used:
                out[name] = (name, 1.0)
    return out


#: The most memory a resampled import may take, bytes: the resampling grid is made before anything is
#: written, so a few rows spanning a long time with a short ``dt`` would otherwise take any amount.
MAX_IMPORT_BYTES = 1 << 30
#: What one resampled sample takes while the log is made: 8 bytes in each of the log's fields, in the
#: grid and in a mask (measured: about 120 bytes a sample, 185 MB peak for 1e6 samples).
IMPORT_BYTES_PER_SAMPLE = 8 * (len(ALL_FIELDS) + 2)
#: The most samples an import may make (the memory bound above, in samples).
MAX_SAMPLES = MAX_IMPORT_BYTES // IMPORT_BYTES_PER_SAMPLE


def import_csv(path, mapping: Mapping[str, str] | None = None, units: Mapping[str, str] | None = None,
               out=None, *, params=None, constants: Mapping[str, float] | None = None,
               scenario: Mapping[str, Any] | None = None, dt_s: float | None = None, gap_factor: float = 3.0,
               gap_policy: str = "interpolate", start_s: float | None = None,
               duration_s: float | None = None) -> ImportResult:
    """Import a CSV recording into a run log (``out``, MCAP; ``None`` = only return the signals).

    Parameters
    ----------
    path : CSV file.
    mapping : ``{column: field}`` (``-field`` flips the sign).
    units : ``{column: unit}``; default SI, pressures absolute Pa (see :data:`UNITS`).
    params : parameter file or :class:`TestbedParams` (atmospheric pressure, and the log's ``params``).
    constants : ``{field: value}`` (SI) for fields the recording lacks, e.g. ``{"payload_kg": 0}``.
    scenario : the scenario the hardware ran (a resolved mapping), kept in the log for ``replay --mode closed``.
    dt_s : resampling period, s (default: the median period if the recording is irregular).
    gap_factor : a period longer than this many median periods is a gap.
    gap_policy : ``"interpolate"`` (flagged) or ``"nan"`` inside gaps.
    start_s, duration_s : keep only this slice of the recording (times after the shift to 0).

    Raises
    ------
    HardwareImportError
        One line naming the row and the column (non-number, time not increasing), a missing
        required column, or an unknown unit.
    """
    if gap_policy not in ("interpolate", "nan"):
        raise HardwareImportError(f"gap_policy = {gap_policy!r}: must be 'interpolate' or 'nan'")
    if not (gap_factor > 1):
        raise HardwareImportError(f"gap_factor = {gap_factor!r}: must be > 1")
    p = params if isinstance(params, TestbedParams) else load_params(params)
    atm = p.gas.atmospheric_pa
    table = read_table(path)
    fmap = _resolve_mapping(table, mapping)
    units = {str(k).strip(): str(v) for k, v in (units or {}).items()}
    mapped_cols = {c for c, _ in fmap.values()}
    for col in units:
        if col not in mapped_cols:
            raise HardwareImportError(f"--units {_show_column(col)}={units[col]}: column {col!r} is not mapped to a field "
                                      f"(use --map {_show_column(col)}=FIELD)")
    constants = dict(constants or {})
    for k, v in constants.items():
        if k not in FIELD_KINDS or k == "t_s":
            raise HardwareImportError(f"--const {k}={v}: unknown field {k!r}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise HardwareImportError(f"--const {k}={v}: must be a finite number (SI)")
        if k in fmap:
            raise HardwareImportError(f"--const {k}={v}: {k} is also mapped from column {fmap[k][0]!r}")
    name = table.path.name
    if "t_s" not in fmap:
        raise HardwareImportError(f"{name}: no time column: map one with --map COLUMN=t_s (columns: "
                                  f"{_show_columns(table.names)})")
    if "angle_rad" not in fmap and "p1_pa" not in fmap and "p2_pa" not in fmap:
        raise HardwareImportError(f"{name}: needs an angle column (--map COLUMN=angle_rad) or a pressure column "
                           f"(--map COLUMN=p1_pa); columns: {', '.join(map(_show_column, table.names))}")
    raw: dict[str, np.ndarray] = {}
    for fld, (col, sign) in fmap.items():
        idx, label = table.column(col)
        unit = units.get(col, "Pa_abs" if FIELD_KINDS[fld] == "pressure" else _si_unit(fld))
        scale, offset = unit_factor(unit, fld, atm, f"--units {_show_column(col)}={unit}" if col in units else f"column {col!r}")
        raw[fld] = sign * (scale * table.numbers(idx, label) + offset) if fld != "t_s" else scale * table.numbers(idx, label)
    t = raw.pop("t_s")
    tcol = fmap["t_s"][0]
    bad = np.nonzero(~np.isfinite(t))[0]
    if bad.size:
        r = int(bad[0])
        raise HardwareImportError(f"{name}: row {table.line_no[r]}, column {short_repr(tcol)}: time {_show_cell(table.rows[r][table.column(tcol)[0]])} "
                           f"is missing or not finite")
    dts = np.diff(t)
    nonmono = np.nonzero(dts <= 0)[0]
    if nonmono.size:
        r = int(nonmono[0]) + 1
        ci = table.column(tcol)[0]
        raise HardwareImportError(f"{name}: row {table.line_no[r]}, column {short_repr(tcol)}: time {short(table.rows[r][ci], 40)} is not "
                                  f"after the previous row's {short(table.rows[r - 1][ci], 40)} (time must increase strictly)")
    if len(t) < 2:
        raise HardwareImportError(f"{name}: needs at least 2 rows, has {len(t)}")
    t0 = float(t[0])
    t = t - t0
    # missing cells: interpolate over the column's finite values, flag the rows
    row_gap = np.zeros(len(t), bool)
    missing_cells = {}
    for fld, x in raw.items():
        ok = np.isfinite(x)
        if ok.all():
            continue
        if not ok.any():
            col = fmap[fld][0]
            raise HardwareImportError(f"{name}: column {col!r} (--map {_show_column(col)}={fld}) holds no number in any row; "
                                      f"map only columns with values (an unmapped field is absent: NaN)")
        missing_cells[fld] = int((~ok).sum())
        raw[fld] = np.interp(t, t[ok], x[ok])
        row_gap |= ~ok
    if "gap" in raw:
        row_gap |= np.nan_to_num(raw.pop("gap")) > 0.5
    dt_med = float(f"{float(np.median(dts)):.9g}")  # 0.009999999999999787 -> 0.01
    regular = bool(np.all(np.abs(dts - dt_med) <= REGULAR_TOLERANCE * dt_med))
    gaps_at = np.nonzero(dts > gap_factor * dt_med)[0]
    gaps = [[float(t[i]), float(t[i + 1])] for i in gaps_at]
    if dt_s is not None and not (dt_s > 0 and math.isfinite(dt_s)):
        raise HardwareImportError(f"dt = {dt_s!r}: must be a positive period, s")
    resampled = (not regular) or dt_s is not None
    if resampled:
        period = float(dt_s) if dt_s is not None else dt_med
        n_float = t[-1] / period + 1
        if not n_float <= MAX_SAMPLES:     # before the grid exists: the memory it would take is refused
            flag = "--dt" if dt_s is not None else "the median period"
            raise HardwareImportError(
                f"{name}: {flag} {period:g} s over {t[-1]:.6g} s resamples to {n_float:.3g} samples, about "
                f"{n_float * IMPORT_BYTES_PER_SAMPLE / 1e9:.3g} GB in memory; at most {MAX_SAMPLES:.3g} samples "
                f"({MAX_IMPORT_BYTES / 1e9:.3g} GB) are allowed: choose --dt >= {t[-1] / (MAX_SAMPLES - 1):.3g} s")
        n = int(math.floor(t[-1] / period + 1e-9)) + 1
        grid = np.arange(n) * period
        sig = {}
        for fld, x in raw.items():
            sig[fld] = resample(t, x, grid, hold=fld in HOLD_FIELDS)
        gap = np.zeros(n, bool)
        for a, b in gaps:
            gap |= (grid > a) & (grid < b)
        if row_gap.any():  # grid samples next to a missing cell
            idx = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 1)
            gap |= row_gap[idx] | row_gap[np.minimum(idx + 1, len(t) - 1)]
        t_out = grid
    else:
        period = dt_med
        sig = dict(raw)
        gap = row_gap.copy()
        t_out = t
    if gap_policy == "nan" and gap.any():
        for fld in sig:
            if fld not in HOLD_FIELDS:
                sig[fld] = np.where(gap, np.nan, sig[fld])
    # slice
    keep = np.ones(len(t_out), bool)
    if start_s is not None:
        keep &= t_out >= start_s - 1e-12
    if duration_s is not None:
        keep &= t_out <= (start_s or 0.0) + duration_s + 1e-12
    if keep.sum() < 2:
        raise HardwareImportError(f"{name}: the slice start {start_s} s, duration {duration_s} s holds fewer than 2 samples "
                           f"(the recording spans 0-{t_out[-1]:.6g} s)")
    t_cut0 = float(t_out[keep][0])
    t_out = t_out[keep] - t_cut0
    sig = {k: v[keep] for k, v in sig.items()}
    gap = gap[keep]
    n = len(t_out)
    full: dict[str, np.ndarray] = {"t_s": t_out}
    for fld in ALL_FIELDS:
        if fld == "t_s":
            continue
        if fld in sig:
            full[fld] = sig[fld]
        elif fld in constants:
            full[fld] = np.full(n, float(constants[fld]))
    fill_references(full)
    filled_nan = fill_required(full, n)
    full["gap"] = gap.astype(float)
    info = {"file": str(table.path.resolve()), "mapping": {f: (("-" if s < 0 else "") + c) for f, (c, s) in fmap.items()},
            "units": units, "constants": constants, "t0_original": t0, "samples_in": len(t),
            "samples": n, "median_period_s": dt_med, "regular": regular, "resampled": resampled,
            "period_s": period, "gap_factor": gap_factor, "gap_policy": gap_policy,
            "gaps_s": [[a - t_cut0, b - t_cut0] for a, b in gaps if b > t_cut0 and a < t_cut0 + t_out[-1]],
            "gap_samples": int(gap.sum()), "missing_cells": missing_cells, "nan_fields": filled_nan,
            "slice_start_s": t_cut0, "atmospheric_pa": atm}
    if out is not None:
        sc = dict(scenario) if scenario else {"name": f"hardware:{table.path.stem}", "kind": "hardware"}
        sc["import"] = info
        write_log(out, full, sc, p.to_dict(), source="hardware")
    return ImportResult(pathlib.Path(out) if out is not None else None, full, info)


def _si_unit(fld: str) -> str:
    u = field_unit(fld)
    return {"N m": "Nm", "rad/s": "rad/s"}.get(u, u)


# ---- export -----------------------------------------------------------------------
def export_csv(log, out) -> pathlib.Path:
    """Write a run log (path or :class:`RunLog`) as CSV: header = field names, SI units, ``%.17g``.

    An existing ``out`` is replaced only if it is a CSV export itself
    (:func:`~pamtwin.outputs.check_csv_output`), and only by a complete file.
    """
    if not isinstance(log, RunLog):
        log = read_log(log)
    keys = contract_order(log.signals)
    arr = np.column_stack([log.signals[k] for k in keys])
    out = check_csv_output(out, inputs=[log.path], flag="export")   # never over a file it could not have written
    with atomic_output(out) as tmp:   # an existing file is replaced only by a complete export
        np.savetxt(tmp, arr, delimiter=",", header=",".join(keys), comments="", fmt="%.17g")
    return out


def import_info(log) -> dict | None:
    sc = log.json_meta("scenario") if hasattr(log, "json_meta") else None
    return sc.get("import") if isinstance(sc, dict) else None


def split_pairs(text: str, what: str, form: str = "COLUMN=FIELD") -> list[tuple[str, str]]:
    """One ``--map``/``--units`` value as ``[(column, value), ...]``.

    The value is one ``COLUMN=VALUE`` or several separated by commas.  The
    value (a field or a unit) is what follows the last ``=``, so a column
    name may hold ``=``; a column name that holds a comma (or a ``"``, or
    begins or ends with a blank) is quoted as a CSV cell is, ``"..."`` with a
    ``"`` inside doubled: ``"Druck, Kammer 1"=p1_pa``.

    >>> split_pairs('t=t_s, "p, bar"=p1_pa,a=b=angle_rad', "--map")
    [('t', 't_s'), ('p, bar', 'p1_pa'), ('a=b', 'angle_rad')]
    """
    out: list[tuple[str, str]] = []
    i, n = 0, len(text)
    while True:
        while i < n and text[i] in " \t":
            i += 1
        if i < n and text[i] == '"':                   # a quoted column name
            j, name = i + 1, []
            while True:
                k = text.find('"', j)
                if k < 0:
                    raise HardwareImportError(f"{what} {text!r}: the quote opened at character {i + 1} is not "
                                              f"closed; quote a column as \"NAME\" (a \" inside doubled: \"\")")
                name.append(text[j:k])
                if text.startswith('""', k):
                    name.append('"')
                    j = k + 2
                    continue
                break
            col, rest = "".join(name).strip(), text[k + 1:]
            eq = len(rest) - len(rest.lstrip(" \t"))
            if not rest[eq:].startswith("="):
                raise HardwareImportError(f"{what} {text!r}: the quoted column \"{col}\" must be followed by "
                                          f"=VALUE (the form is {form})")
            rest = rest[eq + 1:]
            value, sep, after = rest.partition(",")
            if "=" in value or '"' in value:
                raise HardwareImportError(f"{what} {text!r}: {value.strip()!r} after \"{col}\"= is not one value "
                                          f"(the form is {form}, pairs separated by commas)")
            i = n - len(after) if sep else n
        else:
            k = text.find(",", i)
            item = text[i:] if k < 0 else text[i:k]
            col, eq, value = item.rpartition("=")
            col = col.strip()
            if not eq or not col:
                hint = ""
                if k >= 0 and "=" in text[k:]:     # a comma in a column name, most likely
                    name, _, v = text[i:].rpartition("=")
                    hint = (f"; a column name that holds a comma is quoted: {what} "
                            f"'\"{name.strip().replace(chr(34), 2 * chr(34))}\"={v.strip()}'")
                raise HardwareImportError(f"{what} {text!r}: {item.strip()!r} is not {form}{hint}")
            sep = "," if k >= 0 else ""
            i = k + 1 if k >= 0 else n
        value = value.strip()
        if not value:
            raise HardwareImportError(f"{what} {text!r}: no value after {col!r}= (the form is {form})")
        out.append((col, value))
        if not sep:
            return out


def parse_pairs(items: Sequence[str] | None, what: str) -> dict[str, str]:
    """The values of a repeated option as ``{key: value}`` (one-line error otherwise).

    ``--map`` and ``--units`` take :func:`split_pairs`' syntax (comma-separated
    pairs, the value after the last ``=``, a column quoted as ``"..."``);
    other options one ``KEY=VALUE`` each, split at the first ``=``.
    """
    out: dict[str, str] = {}
    for it in items or ():
        if what in ("--map", "--units"):
            pairs = split_pairs(it, what, "COLUMN=FIELD" if what == "--map" else "COLUMN=UNIT")
        else:
            pairs = [parse_key_value(it, what, HardwareImportError, "COLUMN=VALUE")]
        for k, v in pairs:
            out[k] = v
    return out


__all__ = ["import_csv", "export_csv", "read_table", "sniff_delimiter", "UNITS", "HardwareImportError", "import_info",
           "parse_pairs", "split_pairs"]
