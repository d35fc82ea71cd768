"""Quantities in, SI floats out (a strict grammar first, then pint for the units).

A quantity is a plain number (already SI) or a string such as ``"35 km/h"``, ``"873 kg"``,
``"19.5 kN*s/m"``, ``"80 ms"``, ``"9.81 m/s^2"``.  :func:`to_si` converts it to the SI unit a
parameter declares and refuses a wrong dimension.

pint evaluates whatever it is given as an expression (``10**10**10 kg`` pins a CPU for ever), so
a quantity string is read with a strict grammar before pint sees any of it::

    quantity := number [unit]                     at most MAX_QUANTITY_CHARS characters
    number   := [+-] digits [. digits] [e [+-] d{1,3}]
    unit     := ["1" "/"] factor {("*" | "/" | "·" | " ") factor}
    factor   := name [("^" | "**") [+-] digit]  |  "(" unit ")" [power]    (nesting <= 2)
    name     := a letter or "_", then letters, digits or "_"  (kg, km, N, µm, standard_gravity)

Where an acceleration is expected, the unit ``g`` (also ``gn``, ``g0``) is the standard gravity
9.80665 m/s^2, as crash data write it (``"-20 g"``); elsewhere pint reads ``g`` as the gram.

Common units (SI and its prefixes of m, g, s, N, J, W, Pa, Hz; h, min), joined by ``*``, ``/``
or spaces with small powers, are read by a table (``_SIMPLE``) and never reach pint; the rest,
and every unit of a wrong dimension (for pint's words in the message), goes to pint: only the
unit text (``parse_units``).  Conversion factors are cached, so a fit that reads the same
units thousands of times parses each once; so are the grammar's verdict on a unit text and
the SI value of a quantity string, so a model of 100,000 elements that writes ``1 kg`` on every
node reads it once.  The pint registry is built on first use (its parsed definitions cached
on disk), so a model in common units never pays for it.
"""

from __future__ import annotations

import functools
import re
from typing import Any

from netsim.errors import NetsimError

MAX_QUANTITY_CHARS = 80
MAX_PAREN_DEPTH = 2

_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d{1,3})?")
# One token of a unit expression; whitespace is kept because it multiplies ("kg m/s").
_TOKEN = re.compile(
    r"(?P<name>[^\W\d]\w*)|(?P<pow>\^|\*\*)|(?P<op>[*/·])|(?P<num>[+-]?\d+)"
    r"|(?P<lp>\()|(?P<rp>\))|(?P<sp>\s+)"
)


@functools.cache
def registry():
    import pint

    try:
        return pint.UnitRegistry(cache_folder=":auto:")
    except Exception:  # no writable cache folder, or no flexcache: parse every time
        return pint.UnitRegistry()


def shorten(value: Any, limit: int = 40) -> str:
    """``repr`` of a user value, cut to ``limit`` characters so an error stays one short line."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[: limit - 5]}...{text[-2:]}"


def split_quantity(text: str) -> tuple[float, str]:
    """``(number, unit text)`` of a quantity string, by the module's grammar (pint unused).

    Raises :class:`NetsimError` for anything else, in time linear in the (bounded) length.
    """
    s = text.strip()
    if len(s) > MAX_QUANTITY_CHARS:
        raise NetsimError(
            f"quantity {shorten(text)} is {len(s)} characters long, more than "
            f"{MAX_QUANTITY_CHARS} (write a number and a unit, e.g. '12.5 N/m')"
        )
    m = _NUMBER.match(s)
    if not m:
        raise NetsimError(
            f"cannot read {shorten(text)} as a quantity: it must start with a number "
            "(write e.g. '12.5 N/m')"
        )
    unit = s[m.end() :].strip()
    if unit and not _unit_ok(unit):
        raise NetsimError(
            f"cannot read {shorten(text)} as a quantity (write a number, then unit names joined "
            "by *, / or spaces with small integer powers, e.g. '12.5 kN*s/m' or '9.81 m/s^2')"
        )
    return float(m.group()), unit


@functools.lru_cache(maxsize=4096)
def _unit_ok(unit: str) -> bool:
    """True when ``unit`` follows the ``unit`` rule of the grammar (a token state machine)."""
    tokens = []
    pos = 0
    while pos < len(unit):
        m = _TOKEN.match(unit, pos)
        if not m:
            return False
        tokens.append((m.lastgroup, m.group()))
        pos = m.end()
    # spaces around operators are layout; between two operands they multiply
    cleaned: list[tuple[str, str]] = []
    for i, (kind, tok) in enumerate(tokens):
        if kind != "sp":
            cleaned.append((kind, tok))
            continue
        prev = tokens[i - 1][0] if i else None
        nxt = tokens[i + 1][0] if i + 1 < len(tokens) else None
        if prev in ("name", "rp", "num") and nxt in ("name", "lp"):
            cleaned.append(("op", "*"))
    # states: "operand" (a name, "(" or the leading "1" of "1/s" must come), "exponent" (after
    # ^ or **), "after" (an operand ended: power, operator or ")" may come), "done" (an exponent
    # ended: operator or ")" may come)
    depth, state = 0, "operand"
    for i, (kind, tok) in enumerate(cleaned):
        if state == "operand":
            if kind == "name":
                state = "after"
            elif kind == "lp" and depth < MAX_PAREN_DEPTH:
                depth += 1
            elif kind == "num" and tok == "1" and i == 0 and cleaned[1:2] == [("op", "/")]:
                state = "done"
            else:
                return False
        elif state == "exponent":
            if kind != "num" or len(tok.lstrip("+-")) != 1:
                return False
            state = "done"
        elif kind == "pow" and state == "after":
            state = "exponent"
        elif kind == "op":
            state = "operand"
        elif kind == "rp" and depth > 0:
            depth -= 1
            state = "after"
        else:
            return False
    return state in ("after", "done") and depth == 0


GRAVITY = ("g", "gn", "g0")  # unit texts read as the standard gravity 9.80665 m/s^2
_ACCELERATION = {"[length]": 1, "[time]": -2}


# The common units, read without pint: building pint's registry is most of a small model's
# cold start (half a second).  Dimensions are exponents of (kg, m, s); anything not in this
# table (or in parentheses) goes to pint, and so does every unit whose dimension is wrong, for
# pint's words in the message.
_BASE = {
    "m": (1.0, (0, 1, 0)),
    "g": (1e-3, (1, 0, 0)),  # the gram; the gravity only where an acceleration goes
    "s": (1.0, (0, 0, 1)),
    "N": (1.0, (1, 1, -2)),
    "J": (1.0, (1, 2, -2)),
    "W": (1.0, (1, 2, -3)),
    "Pa": (1.0, (1, -1, -2)),
    "Hz": (1.0, (0, 0, -1)),
}
_PREFIX = {"": 1.0, "k": 1e3, "M": 1e6, "G": 1e9, "c": 1e-2, "m": 1e-3, "u": 1e-6, "µ": 1e-6}
_SIMPLE = {p + b: (f * v, d) for b, (v, d) in _BASE.items() for p, f in _PREFIX.items()}
_SIMPLE.update({"h": (3600.0, (0, 0, 1)), "min": (60.0, (0, 0, 1))})
_SIMPLE.pop("Ms")  # not a unit anyone means
_GRAVITY_SI = (9.80665, (0, 1, -2))


def _simple(unit: str) -> tuple[float, tuple[int, ...]] | None:
    """(SI factor, dimension) of a unit of names from ``_SIMPLE`` joined by ``*``, ``/`` or
    spaces with small powers (no parentheses); None for anything else."""
    if not unit:
        return 1.0, (0, 0, 0)
    factor, dims, sign, pending = 1.0, [0, 0, 0], 1, None
    pos, expect_power, last = 0, False, "op"
    for m in _TOKEN.finditer(unit):
        if m.start() != pos:
            return None
        pos = m.end()
        kind, tok = m.lastgroup, m.group()
        if kind != "sp":
            if kind == "name" and last != "op":
                sign = 1  # a space between two operands multiplies: "kg m/s" is kg*m/s
            last = kind
        if kind == "name":
            if tok not in _SIMPLE:
                return None
            pending = (_SIMPLE[tok], sign)
            f, d = _SIMPLE[tok]
            factor *= f**sign
            dims = [a + sign * b for a, b in zip(dims, d)]
        elif kind == "pow":
            expect_power = True
        elif kind == "num":
            if expect_power and pending is not None:
                (f, d), sg = pending
                n = int(tok) - 1  # the name already counted once
                factor *= f ** (sg * n)
                dims = [a + sg * n * b for a, b in zip(dims, d)]
                expect_power, pending = False, None
            elif tok == "1" and pos == len(tok):
                pass  # the leading 1 of 1/s
            else:
                return None
        elif kind == "op":
            sign = -1 if tok == "/" else 1
        elif kind == "sp":
            continue
        else:  # parentheses: pint
            return None
    if pos != len(unit) or expect_power:
        return None
    return factor, tuple(dims)


def _fast_factor(unit: str, target: str) -> float | None:
    """:func:`_factor` without pint where both units are simple and agree (else None)."""
    goal = _simple(target)
    if goal is None:
        return None
    if unit in GRAVITY and goal[1] == _GRAVITY_SI[1]:
        return _GRAVITY_SI[0] / goal[0]
    source = _simple(unit)
    if source is None or source[1] != goal[1]:
        return None
    return source[0] / goal[0]


@functools.lru_cache(maxsize=1024)
def _factor(unit: str, target: str) -> float:
    """SI value of one ``unit`` expressed in ``target`` (checked for dimension)."""
    fast = _fast_factor(unit, target)
    if fast is not None:
        return fast
    ureg = registry()
    goal = ureg.parse_units(target) if target else ureg.dimensionless
    if unit in GRAVITY and ureg.Quantity(1, goal).dimensionality == _ACCELERATION:
        unit = "standard_gravity"  # pint's g is the gram; where an acceleration goes, it is g0
    try:
        source = ureg.parse_units(unit)
    except Exception:
        raise NetsimError(
            f"unknown unit '{unit}' (write SI or common units such as kg, m, s, N, km/h, ms)"
        ) from None
    if ureg.Quantity(1, source).dimensionality != ureg.Quantity(1, goal).dimensionality:
        shown = f"{ureg.Quantity(1, source).units:~}" or "no unit"
        gram = unit in GRAVITY and " (g is the gravity only where an acceleration goes)"
        raise NetsimError(
            f"has units of {shown} ({ureg.Quantity(1, source).dimensionality}), expected "
            f"{target or 'no unit'} ({ureg.Quantity(1, goal).dimensionality}){gram or ''}"
        )
    if ureg.Quantity(0.0, source).to(goal).magnitude != 0.0:
        # an offset scale (degC): a factor would be wrong
        raise NetsimError(f"unit '{unit}' has an offset; write the value in {target}")
    return float(ureg.Quantity(1.0, source).to(goal).magnitude)


def unit_factor(unit: Any, target: str) -> float:
    """The SI value of one ``unit`` (a unit text such as ``"mm"``) in ``target`` (``"m"``):
    read by the grammar, then pint; a wrong dimension is a :class:`NetsimError`."""
    text = unit.strip() if isinstance(unit, str) else ""
    if not text or len(text) > MAX_QUANTITY_CHARS or not _unit_ok(text):
        raise NetsimError(
            f"cannot read {shorten(unit)} as a unit (write unit names joined by *, / or spaces, "
            "e.g. mm, kN or N*s/m)"
        )
    try:
        return _factor(text, target)
    except NetsimError as exc:
        if exc.message.startswith("has units"):
            raise NetsimError(f"'{text}' {exc.message}") from None
        raise


def to_si(value: Any, unit: str) -> float:
    """``value`` (number or quantity string) in the SI unit ``unit`` (``""``: dimensionless)."""
    kind = type(value)
    if kind is float or kind is int:  # the common case first (not a bool: its type is bool)
        return float(value)
    if kind is str:
        return _text_to_si(value, unit)
    if isinstance(value, bool):
        raise NetsimError(f"expected a quantity in {unit or 'no unit'}, got {value!r}")
    if isinstance(value, int | float):
        return float(value)
    if not isinstance(value, str):
        raise NetsimError(
            f"expected a number or a quantity such as '10 {unit}', got {shorten(value)}"
        )
    return _text_to_si(value, unit)


@functools.lru_cache(maxsize=65536)
def _text_to_si(value: str, unit: str) -> float:
    """:func:`to_si` of a quantity string (cached: a failure raises again, a success is a
    float, the same every time)."""
    if len(value) <= MAX_QUANTITY_CHARS:
        try:
            return float(value)  # YAML 1.1 reads "1e5" as a string: a bare number is SI
        except ValueError:
            pass
    number, unit_text = split_quantity(value)
    if not unit_text:
        return number
    try:
        return number * _factor(unit_text, unit)
    except NetsimError as exc:
        if exc.message.startswith("has units"):
            raise NetsimError(f"'{value.strip()}' {exc.message}") from None
        raise
