"""Networks that cannot be reduced are refused with errors that name the nodes at fault."""

import pytest

import netsim
from netsim import Network, ReductionError


def reduce(net: Network):
    return netsim.reduce(netsim.assemble(net))


def test_zero_mass_node_with_nothing_attached():
    net = (
        Network()
        .mass("car", 873, v0=9.86)
        .node("lonely")
        .fixed("pole")
        .spring("k", "car", "pole", 1e5)
    )
    with pytest.raises(ReductionError, match="'lonely'") as err:
        reduce(net)
    assert err.value.nodes == ["lonely"]


def test_zero_mass_node_with_only_a_force():
    net = (
        Network()
        .mass("car", 873, v0=9.86)
        .node("free")
        .fixed("pole")
        .spring("k", "car", "pole", 1e5)
        .force("push", "free", 10.0)
    )
    with pytest.raises(ReductionError, match="'free'"):
        reduce(net)


def test_floating_subnetwork_without_mass_or_fixed_node():
    net = (
        Network()
        .mass("car", 873, v0=9.86)
        .fixed("pole")
        .spring("k", "car", "pole", 1e5)
        .node("a")
        .node("b")
        .node("c")
        .spring("ab", "a", "b", 1e4)
        .damper("bc", "b", "c", 1e3)
    )
    with pytest.raises(ReductionError, match="no mass and no fixed node") as err:
        reduce(net)
    assert sorted(err.value.nodes) == ["a", "b", "c"]


def test_balances_that_really_are_singular_are_refused_naming_the_nodes():
    """car -k- j0 -gap- pole, the elastic gap open: j0 is first-order (the gap damps), but in
    this state its balance has no velocity term (the gap acts only in contact), so it cannot
    give j0's velocity.  (car -k1- j1 -c- j2 -k2- pole, refused before issue 10, reduces: see
    test_mixed_reduction.py.)"""
    net = (
        Network()
        .mass("car", 873, v0=9.86)
        .node("j0")
        .fixed("pole")
        .spring("k", "car", "j0", 1e5)
        .add("g", "elastic-gap", "j0", "pole", k=1e5, c=1e3, gap=0.05)
    )
    with pytest.raises(ReductionError, match="singular") as err:
        reduce(net)
    assert err.value.nodes == ["j0"]


def test_inconsistent_initial_velocity_of_zero_mass_node():
    net = (
        Network()
        .mass("car", 873, v0=9.86)
        .node("joint", v0=3.0)
        .fixed("pole")
        .damper("c", "car", "joint", 2e4)
        .spring("k", "joint", "pole", 5e5)
    )
    with pytest.raises(ReductionError, match="'joint': v0 = 3 m/s is inconsistent"):
        reduce(net)


def test_consistent_initial_values_are_accepted_and_computed():
    net = (
        Network()
        .mass("car", 873, v0=9.86)
        .node("joint", v0=9.86)
        .fixed("pole")
        .damper("c", "car", "joint", 2e4)
        .spring("k", "joint", "pole", 5e5)
    )
    ode = reduce(net)  # v_joint = v_car when the spring is undeflected: consistent
    x, v, a, z = ode.motion(*_at0(ode))
    assert v[ode.dae.index("joint"), 0] == pytest.approx(9.86)


def _at0(ode):
    import numpy as np

    return np.zeros(1), ode.y0[:, None]


@pytest.mark.parametrize(
    "build, message",
    [
        (lambda n: n.mass("m", -1.0), "mass must be > 0"),
        (lambda n: n.node("m", mass=float("nan")), "mass must be >= 0"),
        (lambda n: n.mass("m", 1.0).mass("m", 2.0), "duplicate name 'm'"),
        (lambda n: n.mass("m", 1.0).spring("k", "m", "pol", 1e3), "unknown node 'pol'"),
        (lambda n: n.mass("m", 1.0).fixed("p").spring("k", "m", "p", 0.0), "k must be > 0"),
        (
            lambda n: n.mass("m", 1.0).fixed("p").add("k", "sprung", "m", "p", k=1.0),
            "did you mean 'spring'",
        ),
        (
            lambda n: n.mass("m", 1.0).fixed("p").add("k", "spring", "m", "p", k=1.0, q=2),
            "unknown parameter 'q'",
        ),
        (
            lambda n: n.mass("m", 1.0).fixed("p").add("c", "damper", "m", "p"),
            "missing parameter 'c'",
        ),
        (lambda n: n.mass("m", 1.0).spring("k", "m", "m", 1.0), "to itself"),
    ],
)
def test_bad_building_blocks(build, message):
    with pytest.raises(netsim.NetsimError, match=message):
        build(Network())
