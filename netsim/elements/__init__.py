"""Element types.  Importing this package registers the built-in ones."""

from netsim.elements import (  # noqa: F401  (registration)
    contact,
    crush,
    dampers,
    friction,
    hysteresis,
    impact,
    linear,
    nonlinear,
    rigid,
    sources,
)
from netsim.elements.base import (
    Element,
    Parameter,
    TwoNodeElement,
    element_type,
    element_types,
    register,
)

__all__ = ["Element", "Parameter", "TwoNodeElement", "element_type", "element_types", "register"]
