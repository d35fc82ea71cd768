"""netsim: acausal lumped-parameter networks for vehicle crash models.

Pipeline: :class:`Network` (nodes and elements) -> :func:`assemble` (the DAE) -> :func:`reduce`
(the explicit ODE) -> :func:`simulate` (solve_ivp) -> :class:`Results`.

Conventions: SI units; one axis with +x toward the obstacle; a two-node element's deflection is
``x_from - x_to`` and its force is positive in compression (see ``netsim.elements.base``).

The pipeline is imported with the package; the rest of the names below when first used (PEP
562), so that a command does not pay for the modules it does not need (linearization, sweeps,
the closed forms, the installed version's metadata: a good part of a short run).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

# eager: ``assemble`` and ``reduce`` are also the names of their modules, which an import of
# the module would bind here in place of the function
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

if TYPE_CHECKING:
    from netsim import closed_forms
    from netsim._version import __version__
    from netsim.linearization import Linearization, LinearizationError, linearize
    from netsim.results import Results
    from netsim.solve import Event, max_crush, simulate
    from netsim.sweeps import SweepResult, sweep

# name -> the module that defines it ("" for a submodule of that name)
_LAZY = {
    "Event": "netsim.solve",
    "Linearization": "netsim.linearization",
    "LinearizationError": "netsim.linearization",
    "Results": "netsim.results",
    "__version__": "netsim._version",
    "closed_forms": "",
    "linearize": "netsim.linearization",
    "max_crush": "netsim.solve",
    "simulate": "netsim.solve",
    "sweep": "netsim.sweeps",
    "SweepResult": "netsim.sweeps",
}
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


def __getattr__(name: str) -> Any:
    where = _LAZY.get(name)
    if where is None:
        raise AttributeError(f"module 'netsim' has no attribute '{name}'")
    value = (
        importlib.import_module(f"netsim.{name}")
        if where == ""
        else getattr(importlib.import_module(where), name)
    )
    globals()[name] = value  # once: later lookups find it as a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
