"""Force-deflection curves given by a user: read, converted to SI and checked in one place.

A parameter of ``kind="curve"`` (see :class:`netsim.elements.base.Parameter`) reaches its element
as a float array of shape (2, n): row 0 the deflections [m], strictly increasing, row 1 the
forces [N], each >= 0 (a loading curve in compression; compression is positive, see
:mod:`netsim.elements.base`).  A user gives it as

* a mapping of two lists, every entry an SI number or a quantity string with units (a model
  file may also name one of its ``parameters``)::

      curve: {deflection: [0 m, 0.1 m, 0.3 m], force: [0 N, 150 kN, 180 kN]}

* a mapping naming a CSV file, relative to the model file's folder (or absolute), whose columns
  ``crush`` [m] and ``force`` [N] are read, only the rows of ``branch`` ``loading`` where that
  column exists (what ``netsim crush-curve`` writes)::

      curve: {file: curve.csv}
      curve: {file: test.csv, deflection_col: s, force_col: F, deflection_unit: mm,
              force_unit: kN}

* in Python also an array-like of shape (2, n), or a pair ``(deflections, forces)``, in SI.

Every refusal is a :class:`CurveError`, whose ``path`` is the key path inside the curve
(``("force", 2)``) so that the model-file front end can name ``file:line
elements.crush.curve.force[2]`` and the Python API ``curve.force[2]``.
"""

from __future__ import annotations

import csv
import difflib
import functools
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from netsim.errors import KeyPathError, NetsimError
from netsim.textio import read_text
from netsim.units import shorten, to_si, unit_factor

INLINE_KEYS = ("deflection", "force")
FILE_KEYS = ("file", "deflection_col", "force_col", "deflection_unit", "force_unit")
FILE_DEFAULTS = {
    "deflection_col": "crush",
    "force_col": "force",
    "deflection_unit": "m",
    "force_unit": "N",
}
BRANCH_COL = "branch"
LOADING = "loading"
MIN_POINTS = 2
MAX_CSV_BYTES = 10 * 2**20  # a measured curve has thousands of rows, not millions

#: The JSON Schema of a curve in a model file (``netsim schema``).
JSON_SCHEMA: dict[str, Any] = {
    "description": "a force-deflection table: deflections [m] strictly increasing, forces "
    "[N] >= 0, inline or from a CSV file",
    "oneOf": [
        {
            "title": "inline curve",
            "type": "object",
            "properties": {
                "deflection": {
                    "type": "array",
                    "minItems": MIN_POINTS,
                    "items": {"type": ["number", "string"]},
                    "description": "deflections [m], strictly increasing: SI numbers, "
                    "quantities such as '0.1 m' or parameter names",
                },
                "force": {
                    "type": "array",
                    "minItems": MIN_POINTS,
                    "items": {"type": ["number", "string"]},
                    "description": "forces [N] >= 0, one per deflection: SI numbers, "
                    "quantities such as '150 kN' or parameter names",
                },
            },
            "required": list(INLINE_KEYS),
            "additionalProperties": False,
        },
        {
            "title": "curve from a CSV file",
            "type": "object",
            "properties": {
                "file": {
                    "type": "string",
                    "description": "CSV file, relative to the model file's folder or absolute; "
                    f"only the rows whose '{BRANCH_COL}' is '{LOADING}' where that column exists",
                },
                "deflection_col": {
                    "type": "string",
                    "default": FILE_DEFAULTS["deflection_col"],
                    "description": "column of the deflections",
                },
                "force_col": {
                    "type": "string",
                    "default": FILE_DEFAULTS["force_col"],
                    "description": "column of the forces",
                },
                "deflection_unit": {
                    "type": "string",
                    "default": FILE_DEFAULTS["deflection_unit"],
                    "description": "unit of the deflection column (a length, e.g. mm)",
                },
                "force_unit": {
                    "type": "string",
                    "default": FILE_DEFAULTS["force_unit"],
                    "description": "unit of the force column (a force, e.g. kN)",
                },
            },
            "required": ["file"],
            "additionalProperties": False,
        },
    ],
}

Convert = Callable[[Any, str], float]  # (value, SI unit) -> float, raising NetsimError


class CurveError(KeyPathError):
    """A curve that cannot be used; ``path`` is where in the curve (``("force", 2)``)."""


def key_path(path: Sequence[Any]) -> str:
    """``("curve", "force", 2)`` -> ``"curve.force[2]"``: list items in brackets."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def read_curve(
    value: Any, folder: str | Path | None = None, convert: Convert = to_si
) -> np.ndarray:
    """The curve ``value`` as a float array (2, n) in SI, checked (see the module docstring).

    ``folder``: where a relative ``file:`` is looked for (None: the working directory);
    ``convert``: reads one entry of an inline list in an SI unit (the model file's adds
    parameter names).  Raises :class:`CurveError`.
    """
    if isinstance(value, Mapping):
        return _from_mapping(value, folder, convert)
    if isinstance(value, str | bytes) or not isinstance(value, np.ndarray | Sequence):
        raise CurveError(
            "a curve is {deflection: [0 m, 0.1 m, ...], force: [0 N, 150 kN, ...]} or "
            f"{{file: PATH}} (in Python also an array (2, n) in SI), got {shorten(value)}"
        )
    return _from_array(value, convert)


# -- the forms --------------------------------------------------------------------------------
def _from_mapping(value: Mapping, folder: str | Path | None, convert: Convert) -> np.ndarray:
    allowed = INLINE_KEYS + FILE_KEYS
    for key in value:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            raise CurveError(
                f"unknown key '{key}' in a curve ({hint}a curve has {' and '.join(INLINE_KEYS)}, "
                f"or {', '.join(FILE_KEYS)})",
                (key,),
            )
    if "file" in value:
        both = [k for k in INLINE_KEYS if k in value]
        if both:
            raise CurveError(
                f"a curve is read from file: or given by deflection: and force:, not both; "
                f"remove '{both[0]}' or 'file'",
                (both[0],),
            )
        options = {}
        for key, default in FILE_DEFAULTS.items():
            given = value.get(key, default)
            if not isinstance(given, str) or not given.strip():
                raise CurveError(f"{key} must be a name, got {shorten(given)}", (key,))
            options[key] = given.strip()
        return _from_file(value["file"], folder, given_keys=set(value), **options)
    stray = [k for k in FILE_KEYS if k in value]
    if stray:
        raise CurveError(
            f"'{stray[0]}' applies to a curve read from a CSV file (file: PATH); an inline "
            "curve gives every entry with its unit, e.g. [0 mm, 50 mm]",
            (stray[0],),
        )
    for key, example in (("deflection", "[0 m, 0.1 m]"), ("force", "[0 N, 150 kN]")):
        if key not in value:
            raise CurveError(
                f"missing '{key}' (a curve gives deflection: and force: lists, e.g. "
                f"{key}: {example}, or file: PATH)",
                (key,),
            )
    rows = []
    for key, unit in (("deflection", "m"), ("force", "N")):
        items = value[key]
        if isinstance(items, str | bytes) or not isinstance(items, Sequence | np.ndarray):
            raise CurveError(
                f"{key} must be a list of quantities in {unit}, e.g. [0 {unit}, 1 {unit}], got "
                f"{shorten(items)}",
                (key,),
            )
        rows.append(_entries(items, unit, key, convert))
    return _checked(rows[0], rows[1], lambda key, i: ((key, i), ""))


def _from_array(value: Any, convert: Convert) -> np.ndarray:
    if (
        not isinstance(value, np.ndarray)
        and len(value) == 2
        and all(isinstance(r, Sequence | np.ndarray) and not isinstance(r, str) for r in value)
    ):
        # a pair (deflections, forces): entries may be numbers or quantity strings
        d = _entries(value[0], "m", "deflection", convert)
        f = _entries(value[1], "N", "force", convert)
        return _checked(d, f, lambda key, i: ((key, i), ""))
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise CurveError(
            "a curve array must hold numbers (deflections [m], forces [N]) in two rows of "
            f"equal length, got {shorten(value)}"
        ) from None
    if arr.ndim == 2 and arr.shape[1] == 2 and arr.shape[0] != 2:
        raise CurveError(
            f"a curve array has 2 rows (deflections, forces), got shape {arr.shape}: pass its "
            "transpose (array.T)"
        )
    if arr.ndim != 2 or arr.shape[0] != 2:
        raise CurveError(
            f"a curve array has shape (2, n): deflections [m], then forces [N]; got shape "
            f"{arr.shape}"
        )
    return _checked(arr[0], arr[1], lambda key, i: ((key, i), ""))


def _entries(items: Sequence, unit: str, key: str, convert: Convert) -> np.ndarray:
    out = np.empty(len(items))
    for i, item in enumerate(items):
        if isinstance(item, np.generic):  # an entry of a numpy array: its Python value
            item = item.item()
        try:
            out[i] = convert(item, unit)
        except NetsimError as exc:
            raise CurveError(exc.message, (key, i)) from None
        except (TypeError, ValueError):
            raise CurveError(
                f"expected a number in {unit} or a quantity such as '1 {unit}', got "
                f"{shorten(item)}",
                (key, i),
            ) from None
    return out


def _checked(
    d: np.ndarray, f: np.ndarray, locate: Callable[[str, int], tuple[tuple, str]]
) -> np.ndarray:
    """``np.vstack([d, f])`` once the rules hold.  ``locate(key, i)`` gives the key path and
    the message prefix of point ``i`` of row ``key`` ("deflection" or "force")."""
    d, f = np.asarray(d, dtype=float), np.asarray(f, dtype=float)
    if len(d) != len(f):
        path, _ = locate("force", min(len(d), len(f)))
        raise CurveError(
            f"{len(d)} deflection(s) but {len(f)} force(s): give one force per deflection",
            path[:1],
        )
    if len(d) < MIN_POINTS:
        path, prefix = locate("deflection", 0)
        raise CurveError(
            f"{prefix}a curve needs at least {MIN_POINTS} points, got {len(d)}", path[:1]
        )
    for key, row, unit in (("deflection", d, "m"), ("force", f, "N")):
        bad = np.flatnonzero(~np.isfinite(row))
        if len(bad):
            path, prefix = locate(key, int(bad[0]))
            raise CurveError(
                f"{prefix}{key} {row[bad[0]]} {unit} is not finite: every value of a curve must "
                "be a finite number",
                path,
            )
    steps = np.flatnonzero(np.diff(d) <= 0)
    if len(steps):
        i = int(steps[0]) + 1
        path, prefix = locate("deflection", i)
        raise CurveError(
            f"{prefix}deflections must be strictly increasing: point {i} has {d[i]:g} m after "
            f"{d[i - 1]:g} m (sort the points, or drop the repeated one)",
            path,
        )
    negative = np.flatnonzero(f < 0)
    if len(negative):
        i = int(negative[0])
        path, prefix = locate("force", i)
        raise CurveError(
            f"{prefix}force {f[i]:g} N at point {i} is negative: a loading curve in compression "
            "has forces >= 0 (compression is positive)",
            path,
        )
    return np.vstack([d, f])


# -- CSV files ----------------------------------------------------------------------------------
def resolve(file: str, folder: str | Path | None) -> Path:
    """``file`` as a path: absolute as given, else relative to ``folder`` (None: the working
    directory)."""
    p = Path(os.path.expanduser(file))
    return p if p.is_absolute() or folder is None else Path(folder) / p


def _from_file(
    file: Any,
    folder: str | Path | None,
    deflection_col: str,
    force_col: str,
    deflection_unit: str,
    force_unit: str,
    given_keys: set,
) -> np.ndarray:
    factors = {}
    for key, unit, target in (
        ("deflection_unit", deflection_unit, "m"),
        ("force_unit", force_unit, "N"),
    ):
        try:
            factors[target] = unit_factor(unit, target)
        except NetsimError as exc:
            raise CurveError(exc.message, (key,)) from None
    table = read_columns(
        file,
        folder,
        {"deflection_col": deflection_col, "force_col": force_col},
        given_keys,
        what="curve CSV",
        example="crush,force,branch",
        branch=True,
    )
    return _checked(
        table.rows[0] * factors["m"], table.rows[1] * factors["N"], lambda key, i: table.locate(i)
    )


@dataclass(frozen=True)
class Columns:
    """Two columns read from a CSV file: ``rows`` (2, n) as written (no unit applied),
    ``lines`` the file's line of every row, ``src`` the path as the messages name it."""

    rows: np.ndarray
    lines: tuple[int, ...]
    src: str

    def locate(self, i: int) -> tuple[tuple, str]:
        """(key path, message prefix ``src:line: ``) of row ``i``, for :func:`_checked`-style
        callbacks: the key is ``file``, the place the CSV's own line."""
        if not self.lines:
            return ("file",), f"{self.src}: "
        return ("file",), f"{self.src}:{self.lines[min(i, len(self.lines) - 1)]}: "


def read_columns(
    file: Any,
    folder: str | Path | None,
    cols: dict[str, str],
    given_keys: set,
    *,
    what: str,
    example: str,
    branch: bool = False,
    error: type[KeyPathError] = CurveError,
) -> Columns:
    """Two numeric columns of the CSV ``file`` (relative to ``folder``), read once per version
    of the file (cached on its modification time and size) and at most ``MAX_CSV_BYTES``.

    ``cols``: the key that names each column -> its name (``{"t": "time_ms", ...}``): a missing
    column is blamed on its key when the user gave it (``given_keys``), else on ``file``.
    ``what`` names the file in messages, ``example`` is a header it could have.  ``branch``:
    keep only the rows whose ``branch`` column is ``loading``, where that column exists (a
    curve CSV of ``netsim crush-curve``).  Raises ``error`` with the key path inside the value.
    """
    if not isinstance(file, str) or not file.strip():
        raise error(f"file must be the path of a CSV file, got {shorten(file)}", ("file",))
    path = resolve(file.strip(), folder)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        hint = "" if Path(file).is_absolute() else " (a relative path starts at the model's folder)"
        raise error(f"no such file '{path}'{hint}", ("file",)) from None
    except OSError as exc:
        raise error(f"cannot read '{path}': {exc.strerror}", ("file",)) from None
    keys, names = tuple(cols), tuple(cols.values())
    try:
        data, lines = _read_columns_cached(
            os.path.abspath(path), st.st_mtime_ns, st.st_size, names, keys, what, example, branch
        )
    except _MissingColumn as exc:
        raise error(exc.message, (exc.key,) if exc.key in given_keys else ("file",)) from None
    except KeyPathError as exc:
        raise error(exc.message, exc.path) from None
    except NetsimError as exc:  # read_text: a folder, a device, binary data, too large
        raise error(str(exc), ("file",)) from None
    return Columns(data.copy(), lines, str(path))


@functools.lru_cache(maxsize=32)
def _read_columns_cached(
    src: str,
    mtime_ns: int,
    size: int,
    cols: tuple[str, str],
    keys: tuple[str, str],
    what: str,
    example: str,
    branch: bool,
) -> tuple[np.ndarray, tuple[int, ...]]:
    # keyed on the file's modification time and size: a fit reads the network thousands of
    # times, the file once; a file changed in between is read again
    text = read_text(src, what, MAX_CSV_BYTES)
    body = [
        (n + 1, ln)
        for n, ln in enumerate(text.splitlines())
        if ln.strip() and not ln.lstrip().startswith("#")
    ]
    if not body:
        raise KeyPathError(
            f"{src}: no header row and no data (a {what} has a header row such as {example})",
            ("file",),
        )
    header = body[0][1]
    delim = next((d for d in (",", ";", "\t") if d in header), ",")
    try:
        table = list(csv.reader((ln for _, ln in body), delimiter=delim))
    except csv.Error as exc:
        raise KeyPathError(f"{src}: not readable as CSV: {exc}", ("file",)) from None
    head = [h.strip() for h in table[0]]
    index = []
    for key, name in zip(keys, cols):
        if name not in head:
            close = difflib.get_close_matches(name, head, n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            raise _MissingColumn(
                f"{src}: no column '{name}' ({hint}columns: {', '.join(head) or 'none'}); name "
                f"the columns with {key}:",
                key,
            )
        index.append(head.index(name))
    col = head.index(BRANCH_COL) if branch and BRANCH_COL in head else None
    values: list[tuple[float, float]] = []
    line_numbers: list[int] = []
    branches = []
    for (line, _), row in zip(body[1:], table[1:]):
        if col is not None:
            tag = row[col].strip() if col < len(row) else ""
            branches.append(tag)
            if tag.lower() != LOADING:
                continue
        pair = []
        for c in index:
            cell = row[c].strip() if c < len(row) else ""
            try:
                pair.append(float(cell))
            except ValueError:
                shown = f"'{shorten(cell)[1:-1]}' is not a number" if cell else "no value"
                raise KeyPathError(
                    f"{src}:{line}: {shown} in column '{head[c]}'", ("file",)
                ) from None
        values.append((pair[0], pair[1]))
        line_numbers.append(line)
    if col is not None and not values:
        seen = ", ".join(sorted(set(branches))) or "none"
        raise KeyPathError(
            f"{src}: no rows with {BRANCH_COL} '{LOADING}' (branches there: {seen})", ("file",)
        )
    data = np.array(values, dtype=float).reshape(-1, 2).T
    data.flags.writeable = False
    return data, tuple(line_numbers)


class _MissingColumn(KeyPathError):
    """A column that is not in the file: blamed on the key that names it, when given."""

    def __init__(self, message: str, key: str) -> None:
        super().__init__(message, ("file",))
        self.key = key


def to_mapping(curve: np.ndarray) -> dict[str, list[float]]:
    """The inline mapping of a curve array (2, n) in SI, as a model file writes it."""
    arr = np.asarray(curve, dtype=float)
    return {"deflection": arr[0].tolist(), "force": arr[1].tolist()}
