"""Element types.  Importing this package registers the built-in ones."""

from netsim.elements import contact, crush, linear, nonlinear, sources  # noqa: F401  (registration)
from netsim.elements.base import (
    Element,
    Parameter,
    TwoNodeElement,
    element_type,
    element_types,
    register,
)

__all__ = ["Element", "Parameter", "TwoNodeElement", "element_type", "element_types", "register"]
