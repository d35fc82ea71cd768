"""Tables given by a user (force-deflection curves, force-rate tables): read, converted to SI
and checked in one place.

A parameter of ``kind="curve"`` (see :class:`netsim.elements.base.Parameter`) reaches its element
as a float array of shape (2, n): row 0 the abscissae, strictly increasing, row 1 the forces [N].
What the abscissa is, and the rule the forces obey, is the table's :class:`Form` (the
parameter's ``form`` attribute, see :func:`form_of`; the default is :data:`DEFLECTION`):

* :data:`DEFLECTION`: a loading curve in compression, deflections [m] and forces each >= 0
  (compression is positive, see :mod:`netsim.elements.base`);
* :data:`RATE`: a damper's force-velocity table, deflection rates [m/s] (negative: extension)
  and forces [N] that never decrease and vanish at rate 0 (so the damper never gives energy
  back).

A user gives a table (shown for :data:`DEFLECTION`; :data:`RATE` has ``rate`` for
``deflection``, with ``rate_col`` and ``rate_unit``) as

* a mapping of two lists, every entry an SI number or a quantity string with units (a model
  file may also name one of its ``parameters``)::

      curve: {deflection: [0 m, 0.1 m, 0.3 m], force: [0 N, 150 kN, 180 kN]}

* a mapping naming a CSV file, relative to the model file's folder (or absolute), whose columns
  ``crush`` [m] and ``force`` [N] are read (:data:`RATE`: ``rate`` [m/s] and ``force``), for a
  loading curve only the rows of ``branch`` ``loading`` where that column exists (what
  ``netsim crush-curve`` writes)::

      curve: {file: curve.csv}
      curve: {file: test.csv, deflection_col: s, force_col: F, deflection_unit: mm,
              force_unit: kN}

* in Python also an array-like of shape (2, n), or a pair ``(abscissae, forces)``, in SI.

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

BRANCH_COL = "branch"
LOADING = "loading"
MIN_POINTS = 2
MAX_CSV_BYTES = 10 * 2**20  # a measured curve has thousands of rows, not millions


@dataclass(frozen=True)
class Form:
    """What a table's abscissa is, and the rule its forces obey.

    ``x``: the key of the abscissa in a mapping (``deflection``, ``rate``), also the stem of
    its CSV options ``x_col`` and ``x_unit``; ``unit``: its SI unit; ``dimension``: what that
    unit measures and ``unit_example`` another unit of it (for messages); ``column``: the CSV
    column read by default; ``noun``: what messages call the table; ``loading``: the forces
    are a loading curve (each >= 0, and a CSV's ``branch`` column selects its ``loading``
    rows), otherwise a damper's table (forces never decreasing, zero at x = 0); ``example``:
    an inline table, for messages.
    """

    x: str
    unit: str
    dimension: str
    unit_example: str
    column: str
    noun: str
    loading: bool
    example: str

    @property
    def inline_keys(self) -> tuple[str, str]:
        return (self.x, "force")

    @property
    def file_keys(self) -> tuple[str, ...]:
        return ("file", f"{self.x}_col", "force_col", f"{self.x}_unit", "force_unit")

    @property
    def file_defaults(self) -> dict[str, str]:
        return {
            f"{self.x}_col": self.column,
            "force_col": "force",
            f"{self.x}_unit": self.unit,
            "force_unit": "N",
        }


#: A loading curve in compression: deflections [m] and forces [N] >= 0.
DEFLECTION = Form(
    "deflection", "m", "a length", "mm", "crush", "curve", True,
    "{deflection: [0 m, 0.1 m, ...], force: [0 N, 150 kN, ...]}",
)
#: A damper's force-velocity table: rates [m/s] and forces [N] never decreasing, 0 N at rest.
RATE = Form(
    "rate", "m/s", "a velocity", "km/h", "rate", "table", False,
    "{rate: [-1 m/s, 0 m/s, 1 m/s], force: [-5 kN, 0 N, 10 kN]}",
)


def form_of(parameter: Any) -> Form:
    """The :class:`Form` of a ``kind="curve"`` parameter: its ``form`` attribute, if any, else
    :data:`DEFLECTION`."""
    return getattr(parameter, "form", DEFLECTION)


def json_schema(form: Form = DEFLECTION) -> dict[str, Any]:
    """The JSON Schema of a table of ``form`` in a model file (``netsim schema``)."""
    x, unit = form.x, form.unit
    rule = "[N] >= 0" if form.loading else f"[N] never decreasing, 0 N at 0 {unit}"
    noun = form.noun
    rows = f" only the rows whose '{BRANCH_COL}' is '{LOADING}' where that column exists"
    return {
        "description": f"a force-{x} {noun}: {x}s [{unit}] strictly increasing, forces {rule}, "
        "inline or from a CSV file",
        "oneOf": [
            {
                "title": f"inline {noun}",
                "type": "object",
                "properties": {
                    x: {
                        "type": "array",
                        "minItems": MIN_POINTS,
                        "items": {"type": ["number", "string"]},
                        "description": f"{x}s [{unit}], strictly increasing: SI numbers, "
                        f"quantities such as '0.1 {unit}' or parameter names",
                    },
                    "force": {
                        "type": "array",
                        "minItems": MIN_POINTS,
                        "items": {"type": ["number", "string"]},
                        "description": f"forces {rule}, one per {x}: SI numbers, "
                        "quantities such as '150 kN' or parameter names",
                    },
                },
                "required": list(form.inline_keys),
                "additionalProperties": False,
            },
            {
                "title": f"{noun} from a CSV file",
                "type": "object",
                "properties": {
                    "file": {
                        "type": "string",
                        "description": "CSV file, relative to the model file's folder or "
                        "absolute" + (f";{rows}" if form.loading else ""),
                    },
                    f"{x}_col": {
                        "type": "string",
                        "default": form.column,
                        "description": f"column of the {x}s",
                    },
                    "force_col": {
                        "type": "string",
                        "default": "force",
                        "description": "column of the forces",
                    },
                    f"{x}_unit": {
                        "type": "string",
                        "default": unit,
                        "description": f"unit of the {x} column ({form.dimension}, e.g. "
                        f"{form.unit_example})",
                    },
                    "force_unit": {
                        "type": "string",
                        "default": "N",
                        "description": "unit of the force column (a force, e.g. kN)",
                    },
                },
                "required": ["file"],
                "additionalProperties": False,
            },
        ],
    }


#: The JSON Schema of a force-deflection curve in a model file (``netsim schema``).
JSON_SCHEMA: dict[str, Any] = json_schema(DEFLECTION)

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
    value: Any,
    folder: str | Path | None = None,
    convert: Convert = to_si,
    form: Form = DEFLECTION,
) -> np.ndarray:
    """The table ``value`` of ``form`` as a float array (2, n) in SI, checked (see the module
    docstring).

    ``folder``: where a relative ``file:`` is looked for (None: the working directory);
    ``convert``: reads one entry of an inline list in an SI unit (the model file's adds
    parameter names).  Raises :class:`CurveError`.
    """
    if isinstance(value, Mapping):
        return _from_mapping(value, folder, convert, form)
    if isinstance(value, str | bytes) or not isinstance(value, np.ndarray | Sequence):
        raise CurveError(
            f"a {form.noun} is {form.example} or "
            f"{{file: PATH}} (in Python also an array (2, n) in SI), got {shorten(value)}"
        )
    return _from_array(value, convert, form)


# -- the forms --------------------------------------------------------------------------------
def _from_mapping(
    value: Mapping, folder: str | Path | None, convert: Convert, form: Form
) -> np.ndarray:
    inline, file_keys, noun, x = form.inline_keys, form.file_keys, form.noun, form.x
    allowed = inline + file_keys
    for key in value:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            raise CurveError(
                f"unknown key '{key}' in a {noun} ({hint}a {noun} has {' and '.join(inline)}, "
                f"or {', '.join(file_keys)})",
                (key,),
            )
    if "file" in value:
        both = [k for k in inline if k in value]
        if both:
            raise CurveError(
                f"a {noun} is read from file: or given by {x}: and force:, not both; "
                f"remove '{both[0]}' or 'file'",
                (both[0],),
            )
        options = {}
        for key, default in form.file_defaults.items():
            given = value.get(key, default)
            if not isinstance(given, str) or not given.strip():
                raise CurveError(f"{key} must be a name, got {shorten(given)}", (key,))
            options[key] = given.strip()
        return _from_file(
            value["file"],
            folder,
            form,
            (options[f"{x}_col"], options["force_col"]),
            (options[f"{x}_unit"], options["force_unit"]),
            given_keys=set(value),
        )
    stray = [k for k in file_keys if k in value]
    if stray:
        raise CurveError(
            f"'{stray[0]}' applies to a {noun} read from a CSV file (file: PATH); an inline "
            f"{noun} gives every entry with its unit, e.g. [0 m{form.unit}, 50 m{form.unit}]",
            (stray[0],),
        )
    unit = form.unit
    for key, example in ((x, f"[0 {unit}, 0.1 {unit}]"), ("force", "[0 N, 150 kN]")):
        if key not in value:
            raise CurveError(
                f"missing '{key}' (a {noun} gives {x}: and force: lists, e.g. "
                f"{key}: {example}, or file: PATH)",
                (key,),
            )
    rows = []
    for key, unit in ((x, form.unit), ("force", "N")):
        items = value[key]
        if isinstance(items, str | bytes) or not isinstance(items, Sequence | np.ndarray):
            raise CurveError(
                f"{key} must be a list of quantities in {unit}, e.g. [0 {unit}, 1 {unit}], got "
                f"{shorten(items)}",
                (key,),
            )
        rows.append(_entries(items, unit, key, convert))
    return _checked(rows[0], rows[1], lambda key, i: ((key, i), ""), form)


def _from_array(value: Any, convert: Convert, form: Form) -> np.ndarray:
    x, unit, noun = form.x, form.unit, form.noun
    if (
        not isinstance(value, np.ndarray)
        and len(value) == 2
        and all(isinstance(r, Sequence | np.ndarray) and not isinstance(r, str) for r in value)
    ):
        # a pair (abscissae, forces): entries may be numbers or quantity strings
        d = _entries(value[0], unit, x, convert)
        f = _entries(value[1], "N", "force", convert)
        return _checked(d, f, lambda key, i: ((key, i), ""), form)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise CurveError(
            f"a {noun} array must hold numbers ({x}s [{unit}], forces [N]) in two rows of "
            f"equal length, got {shorten(value)}"
        ) from None
    if arr.ndim == 2 and arr.shape[1] == 2 and arr.shape[0] != 2:
        raise CurveError(
            f"a {noun} array has 2 rows ({x}s, forces), got shape {arr.shape}: pass its "
            "transpose (array.T)"
        )
    if arr.ndim != 2 or arr.shape[0] != 2:
        raise CurveError(
            f"a {noun} array has shape (2, n): {x}s [{unit}], then forces [N]; got shape "
            f"{arr.shape}"
        )
    return _checked(arr[0], arr[1], lambda key, i: ((key, i), ""), form)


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
    d: np.ndarray,
    f: np.ndarray,
    locate: Callable[[str, int], tuple[tuple, str]],
    form: Form,
) -> np.ndarray:
    """``np.vstack([d, f])`` once the rules of ``form`` hold.  ``locate(key, i)`` gives the
    key path and the message prefix of point ``i`` of row ``key`` (``form.x`` or "force")."""
    x, unit, noun = form.x, form.unit, form.noun
    d, f = np.asarray(d, dtype=float), np.asarray(f, dtype=float)
    if len(d) != len(f):
        path, _ = locate("force", min(len(d), len(f)))
        raise CurveError(
            f"{len(d)} {x}(s) but {len(f)} force(s): give one force per {x}",
            path[:1],
        )
    if len(d) < MIN_POINTS:
        path, prefix = locate(x, 0)
        raise CurveError(
            f"{prefix}a {noun} needs at least {MIN_POINTS} points, got {len(d)}", path[:1]
        )
    for key, row, u in ((x, d, unit), ("force", f, "N")):
        bad = np.flatnonzero(~np.isfinite(row))
        if len(bad):
            path, prefix = locate(key, int(bad[0]))
            raise CurveError(
                f"{prefix}{key} {row[bad[0]]} {u} is not finite: every value of a {noun} must "
                "be a finite number",
                path,
            )
    steps = np.flatnonzero(np.diff(d) <= 0)
    if len(steps):
        i = int(steps[0]) + 1
        path, prefix = locate(x, i)
        raise CurveError(
            f"{prefix}{x}s must be strictly increasing: point {i} has {d[i]:g} {unit} after "
            f"{d[i - 1]:g} {unit} (sort the points, or drop the repeated one)",
            path,
        )
    if form.loading:
        negative = np.flatnonzero(f < 0)
        if len(negative):
            i = int(negative[0])
            path, prefix = locate("force", i)
            raise CurveError(
                f"{prefix}force {f[i]:g} N at point {i} is negative: a loading curve in "
                "compression has forces >= 0 (compression is positive)",
                path,
            )
        return np.vstack([d, f])
    falls = np.flatnonzero(np.diff(f) < 0)
    if len(falls):
        i = int(falls[0]) + 1
        path, prefix = locate("force", i)
        raise CurveError(
            f"{prefix}forces must never decrease: point {i} has {f[i]:g} N after {f[i - 1]:g} N "
            f"(a damper's force grows with the {x})",
            path,
        )
    at_zero = float(interpolate(np.vstack([d, f]), np.zeros(1))[0][0])
    if abs(at_zero) > 1e-12 * float(np.max(np.abs(f))):
        path, prefix = locate("force", int(np.argmin(np.abs(d))))
        raise CurveError(
            f"{prefix}the force at {x} 0 {unit} is {at_zero:g} N (interpolated, or extrapolated "
            f"from the ends), not 0: a damper without a force at rest passes through (0 {unit}, "
            "0 N); add that point or correct the forces",
            path,
        )
    return np.vstack([d, f])


def interpolate(table: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(value, slope) of the piecewise-linear ``table`` (2, n) at ``x`` (any shape),
    extrapolated linearly beyond both ends along the end segments (the slope at a breakpoint
    is that of the segment above it)."""
    xs, fs = table
    j = np.clip(np.searchsorted(xs, x, side="right") - 1, 0, len(xs) - 2)
    slope = (fs[j + 1] - fs[j]) / (xs[j + 1] - xs[j])
    return fs[j] + slope * (x - xs[j]), slope


# -- CSV files ----------------------------------------------------------------------------------
def resolve(file: str, folder: str | Path | None) -> Path:
    """``file`` as a path: absolute as given, else relative to ``folder`` (None: the working
    directory)."""
    p = Path(os.path.expanduser(file))
    return p if p.is_absolute() or folder is None else Path(folder) / p


def _from_file(
    file: Any,
    folder: str | Path | None,
    form: Form,
    cols: tuple[str, str],
    units: tuple[str, str],
    given_keys: set,
) -> np.ndarray:
    """The table of ``form`` in columns ``cols`` (abscissa, force) of a CSV ``file``, in
    ``units`` (abscissa, force)."""
    factors = []
    for key, unit, target in zip((f"{form.x}_unit", "force_unit"), units, (form.unit, "N")):
        try:
            factors.append(unit_factor(unit, target))
        except NetsimError as exc:
            raise CurveError(exc.message, (key,)) from None
    table = read_columns(
        file,
        folder,
        {f"{form.x}_col": cols[0], "force_col": cols[1]},
        given_keys,
        what=f"{form.noun} CSV",
        # a loading curve is the loading branch of a crush-curve CSV; a damper's table has none
        example=f"{form.column},force{',branch' if form.loading else ''}",
        branch=form.loading,
    )
    return _checked(
        table.rows[0] * factors[0], table.rows[1] * factors[1], lambda key, i: table.locate(i), form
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


def to_mapping(curve: np.ndarray, form: Form = DEFLECTION) -> dict[str, list[float]]:
    """The inline mapping of a table of ``form`` (an array (2, n) in SI), as a model file
    writes it."""
    arr = np.asarray(curve, dtype=float)
    return {form.x: arr[0].tolist(), "force": arr[1].tolist()}
