"""netsim: acausal lumped-parameter networks for vehicle crash models.

Pipeline: :class:`Network` (nodes and elements) -> :func:`assemble` (the DAE) -> :func:`reduce`
(the explicit ODE) -> :func:`simulate` (solve_ivp) -> :class:`Results`.

Conventions: SI units; one axis with +x toward the obstacle; a two-node element's deflection is
``x_from - x_to`` and its force is positive in compression (see ``netsim.elements.base``).
"""

from netsim import closed_forms
from netsim._version import __version__
from netsim.assemble import DAE, assemble
from netsim.elements import Element, Parameter, TwoNodeElement, element_types, register
from netsim.errors import (
    AccuracyError,
    NetsimError,
    NetsimWarning,
    ReductionError,
    SolverError,
)
from netsim.linearization import Linearization, LinearizationError, linearize
from netsim.network import Network, Node
from netsim.reduce import ReducedODE, reduce
from netsim.results import Results
from netsim.solve import Event, max_crush, simulate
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
