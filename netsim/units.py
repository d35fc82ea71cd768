"""Quantities in, SI floats out (pint does the parsing and the dimension check).

A quantity is a plain number (already SI) or a string such as ``"35 km/h"``, ``"873 kg"``,
``"19.5 kN*s/m"``, ``"80 ms"``.  :func:`to_si` converts it to the SI unit a parameter declares
and refuses a wrong dimension.  The pint registry is built on first use (and its parsed
definitions cached on disk), so a model given in plain numbers never pays for it.
"""

from __future__ import annotations

import functools
from typing import Any

from netsim.errors import NetsimError


@functools.cache
def registry():
    import pint

    try:
        return pint.UnitRegistry(cache_folder=":auto:")
    except Exception:  # no writable cache folder, or no flexcache: parse every time
        return pint.UnitRegistry()


def to_si(value: Any, unit: str) -> float:
    """``value`` (number or quantity string) in the SI unit ``unit`` (``""``: dimensionless)."""
    if isinstance(value, bool):
        raise NetsimError(f"expected a quantity in {unit or 'no unit'}, got {value!r}")
    if isinstance(value, int | float):
        return float(value)
    if not isinstance(value, str):
        raise NetsimError(f"expected a number or a quantity such as '10 {unit}', got {value!r}")
    try:
        return float(value)  # YAML 1.1 reads "1e5" as a string: a bare number is SI
    except ValueError:
        pass
    ureg = registry()
    try:
        q = ureg.Quantity(value.strip())
    except Exception:
        raise NetsimError(
            f"cannot read '{value}' as a quantity (write e.g. '12.5 {unit or 'm'}')"
        ) from None
    target = ureg.Quantity(1, unit) if unit else ureg.Quantity(1)
    if q.dimensionality != target.dimensionality:
        shown = f"{q.units:~}" or "no unit"
        raise NetsimError(
            f"'{value}' has units of {shown} ({q.dimensionality}), expected {unit or 'no unit'} "
            f"({target.dimensionality})"
        )
    return float(q.to(target.units).magnitude)
