"""netsim: acausal lumped-parameter networks for vehicle crash models.

Pipeline: :class:`Network` (nodes and elements) -> :func:`assemble` (the DAE) -> :func:`reduce`
(the explicit ODE) -> :func:`simulate` (solve_ivp) -> :class:`Results`.

Conventions: SI units; one axis with +x toward the obstacle; a two-node element's deflection is
``x_from - x_to`` and its force is positive in compression (see ``netsim.elements.base``).

The closed forms, the linearization, the sweeps and ``__version__`` (the package metadata) are
imported on first use (PEP 562): ``netsim simulate`` needs none of them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from netsim.assemble import DAE, assemble
from netsim.elements import Element, Parameter, TwoNodeElement, element_types, register
from netsim.errors import (
    AccuracyError,
    NetsimError,
    NetsimWarning,
    ReductionError,
    SolverError,
)
from netsim.network import Network, Node
from netsim.reduce import ReducedODE, reduce
from netsim.results import Results
from netsim.solve import Event, max_crush, simulate

# a name imported on first use -> the module that defines it
_LAZY = {
    "closed_forms": "netsim.closed_forms",
    "__version__": "netsim._version",
    "Linearization": "netsim.linearization",
    "LinearizationError": "netsim.linearization",
    "linearize": "netsim.linearization",
    "SweepResult": "netsim.sweeps",
    "sweep": "netsim.sweeps",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'netsim' has no attribute {name!r}")
    value = importlib.import_module(module)
    if name != module.rsplit(".", 1)[-1]:  # a name in the module, not the module itself
        value = getattr(value, name)
    globals()[name] = value  # the next lookup is a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


if TYPE_CHECKING:  # for type checkers and editors
    from netsim import closed_forms
    from netsim._version import __version__
    from netsim.linearization import Linearization, LinearizationError, linearize
    from netsim.sweeps import SweepResult, sweep

__all__ = [
    "AccuracyError",
    "DAE",
    "Element",
    "Event",
    "Linearization",
    "LinearizationError",
    "NetsimWarning",
    "NetsimError",
    "Network",
    "Node",
    "Parameter",
    "ReducedODE",
    "ReductionError",
    "Results",
    "SolverError",
    "TwoNodeElement",
    "__version__",
    "assemble",
    "closed_forms",
    "element_types",
    "linearize",
    "max_crush",
    "reduce",
    "register",
    "simulate",
    "sweep",
    "SweepResult",
]
