"""Every built-in element type keeps its declared contract: its declared outputs are result
columns, its modes are named, and a run of a car through it closes the energy balance."""

import numpy as np
import pytest

import netsim
from netsim.elements import element_types

BUILT_IN = {n: c for n, c in element_types().items() if c.__module__.startswith("netsim.")}


# dimensionless parameters with a bounded range: a coefficient of restitution, an exponent
BOUNDED = {"e": 0.5, "p": 1.5}


def value(p):
    if p.name in BOUNDED:
        return BOUNDED[p.name]
    if p.kind == "curve":
        return ([0.0, 1.0], [0.0, 4e5])
    if p.name == "N":  # a normal force (friction) is >= 0
        return 5e3
    if p.kind == "function" or p.name == "F":
        return -1e3
    return {"kg": 10.0, "N": 2e5}.get(p.unit, 4e5 if p.unit == "N/m" else 2e3)


@pytest.mark.parametrize("name", sorted(BUILT_IN))
def test_declared_outputs_are_columns_and_the_balance_closes(name):
    cls = BUILT_IN[name]
    params = {p.name: value(p) for p in cls.parameters if p.default is None or p.kind != "number"}
    net = netsim.Network("contract").mass("car", 873.0, v0=9.86).fixed("pole")
    nodes = ("car",) if len(cls.ports) == 1 else ("car", "pole")
    if name == "rigid-link":  # the car would be held by the pole: link it to a body instead
        net.mass("body", 100.0)
        nodes = ("car", "body")
    net.add("e", name, *nodes, **params)
    if len(cls.ports) == 1 or name == "rigid-link":  # nothing else stops the car
        net.spring("s", "car", "pole", k=4e5)
    res = netsim.simulate(net, 0.2, dt=1e-4)
    declared = [o.name for o in cls.declared_outputs]
    assert {f"e.{q}" for q in declared} <= set(res.names), (declared, res.names)
    assert all(np.all(np.isfinite(res[f"e.{q}"])) for q in declared)
    assert len(set(declared)) == len(declared)
    if cls.modes:
        assert "mode" in declared
        modes = res["e.mode"]
        assert set(np.unique(modes)) <= set(range(len(cls.modes)))
        for tr in res.transitions:
            assert tr.element == "e" and tr.old in cls.modes and tr.new in cls.modes
    assert res.energy_balance_error < 1e-6
