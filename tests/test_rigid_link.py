"""The rigid link (issue 10): two nodes contracted into one at assembly, its force an output
from the balance of one side; against the same networks with the nodes merged by hand, and
its refusals (one line naming the nodes; file:line and exit 2 from a model file)."""

import textwrap
from typing import ClassVar

import numpy as np
import pytest

import netsim
from netsim.cli import main
from netsim.elements.base import TwoNodeElement

T_END, DT = 0.3, 1e-3


def _close(a, b, tol=1e-12):
    scale = max(np.max(np.abs(b)), 1e-300)
    return np.max(np.abs(np.asarray(a) - b)) <= tol * scale


def test_two_linked_masses_move_as_their_sum():
    """m1 and m2, linked, on springs and a damper to the wall: one body of m1 + m2.  The link's
    force is m2's balance, written here by hand: the link pushes m2 (its 'to' node) toward
    +x with f, the spring and damper pull it back, so f = m2 a + k2 x + c v."""
    m1, m2, k1, k2, c = 800.0, 200.0, 4e5, 2e5, 3e3
    linked = (
        netsim.Network("linked")
        .mass("m1", m1, v0=10.0)
        .mass("m2", m2)
        .fixed("wall")
        .spring("k1", "m1", "wall", k1)
        .spring("k2", "m2", "wall", k2)
        .damper("c", "m2", "wall", c)
        .add("link", "rigid-link", "m1", "m2")
    )
    merged = (
        netsim.Network("merged")
        .mass("m", m1 + m2, v0=10.0)
        .fixed("wall")
        .spring("k1", "m", "wall", k1)
        .spring("k2", "m", "wall", k2)
        .damper("c", "m", "wall", c)
    )
    ref = netsim.simulate(merged, T_END, dt=DT)
    for method, tol in (("auto", 1e-12), ("LSODA", 1e-7)):
        res = netsim.simulate(linked, T_END, dt=DT, method=method)
        for node in ("m1", "m2"):
            for q in "xva":
                assert _close(res[f"{node}.{q}"], ref[f"m.{q}"], tol), (method, node, q)
        f = m2 * ref["m.a"] + k2 * ref["m.x"] + c * ref["m.v"]
        assert _close(res["link.f"], f, tol), method
        assert np.all(res["link.d"] == 0.0)
        assert res.energy_balance_error < 1e-9
        assert res.masses == ["m1"]  # the body's crush and rebound are the heavier node's


def test_a_mass_linked_to_a_zero_mass_node_of_a_maxwell_chain():
    """car -link- plate -damper- joint -spring- pole is the Maxwell model car -damper- joint
    -spring- pole; the link carries the damper's force (the plate's balance: 0 = f - f_damper,
    the link pushing the plate, its 'to' node, toward +x)."""
    c, k = 19546.0, 578171.0
    linked = (
        netsim.Network("linked")
        .mass("car", 873.0, v0=9.72)
        .node("plate")
        .node("joint")
        .fixed("pole")
        .add("link", "rigid-link", "car", "plate")
        .damper("c", "plate", "joint", c)
        .spring("k", "joint", "pole", k)
    )
    merged = (
        netsim.Network("merged")
        .mass("car", 873.0, v0=9.72)
        .node("joint")
        .fixed("pole")
        .damper("c", "car", "joint", c)
        .spring("k", "joint", "pole", k)
    )
    res, ref = netsim.simulate(linked, T_END, dt=DT), netsim.simulate(merged, T_END, dt=DT)
    for q in "xva":
        assert _close(res[f"plate.{q}"], ref[f"car.{q}"]), q
        assert _close(res[f"car.{q}"], ref[f"car.{q}"]), q
        assert _close(res[f"joint.{q}"], ref[f"joint.{q}"]), q
    assert _close(res["link.f"], ref["c.f"])
    assert res.energy_balance_error < 1e-9


def test_two_zero_mass_nodes_linked_with_an_offset():
    """A link between two zero-mass joints given 5 cm apart keeps them so: the chain is the
    Maxwell model with one joint, and the link carries the chain's force."""
    c, k = 2e4, 5e5
    linked = (
        netsim.Network("linked")
        .mass("car", 873.0, v0=10.0)
        .node("a", x0=0.0)
        .node("b", x0=0.05)
        .fixed("pole", x0=0.05)
        .damper("c", "car", "a", c)
        .add("link", "rigid-link", "a", "b")
        .spring("k", "b", "pole", k)
    )
    merged = (
        netsim.Network("merged")
        .mass("car", 873.0, v0=10.0)
        .node("a", x0=0.0)
        .fixed("pole", x0=0.0)
        .damper("c", "car", "a", c)
        .spring("k", "a", "pole", k)
    )
    res, ref = netsim.simulate(linked, T_END, dt=DT), netsim.simulate(merged, T_END, dt=DT)
    assert _close(res["car.x"], ref["car.x"])
    assert _close(res["a.x"], ref["a.x"])
    assert _close(res["b.x"] - 0.05, ref["a.x"])
    assert _close(res["b.v"], ref["a.v"])
    assert np.allclose(res["link.d"], -0.05, rtol=0, atol=1e-15)
    assert _close(res["link.f"], ref["k.f"])


def test_a_node_linked_to_a_prescribed_node_follows_its_motion():
    """A sled decelerating at 200 m/s^2 from 10 m/s, its seat plate linked to it, and a mass on
    a spring from the plate: the same as the spring on the sled itself.  The link carries the
    spring's force, and the sled's driver the whole reaction."""
    k, m = 2e5, 75.0

    def net(linked: bool) -> netsim.Network:
        n = netsim.Network("sled").node("sled", v0=10.0, prescribed={"acceleration": -200.0})
        base = "sled"
        if linked:
            n.node("plate").add("link", "rigid-link", "plate", "sled")
            base = "plate"
        return n.mass("occupant", m, v0=10.0).spring("belt", "occupant", base, k)

    res, ref = netsim.simulate(net(True), T_END, dt=DT), netsim.simulate(net(False), T_END, dt=DT)
    t = res.t
    assert _close(res["plate.x"], 10.0 * t - 100.0 * t**2)
    assert _close(res["plate.v"], res["sled.v"])
    assert _close(res["occupant.x"], ref["occupant.x"])
    assert _close(res["sled.f"], ref["sled.f"])
    # the plate (from) is pushed toward -x by f: its balance is 0 = f_belt - f (belt from the
    # occupant to the plate pushes the plate toward +x)
    assert _close(res["link.f"], ref["belt.f"])
    assert res.energy_balance_error < 1e-8


def _held(net: netsim.Network) -> netsim.Network:
    return net.mass("car", 873.0, v0=10.0).spring("k", "car", "p", 1e5)


@pytest.mark.parametrize(
    "build, message, nodes",
    [
        (
            lambda n: _held(n.fixed("p").fixed("q")).add("l", "rigid-link", "p", "q"),
            "rigid link 'l' joins fixed node 'p' to fixed node 'q'.*loop with the ground",
            ["p", "q"],
        ),
        (  # a chain of links between fixed nodes
            lambda n: (
                _held(n.fixed("p").node("a").fixed("q"))
                .add("l1", "rigid-link", "p", "a")
                .add("l2", "rigid-link", "a", "q")
            ),
            "rigid link 'l2' joins fixed node 'p' to fixed node 'q' \\(directly or through",
            ["p", "q"],
        ),
        (
            lambda n: _held(
                n.node("p", prescribed={"velocity": 1.0}).node("q", prescribed={"velocity": 2.0})
            ).add("l", "rigid-link", "p", "q"),
            "joins prescribed node 'p' to prescribed node 'q'.*given motion",
            ["p", "q"],
        ),
        (
            lambda n: _held(n.fixed("p").node("q", prescribed={"velocity": 2.0})).add(
                "l", "rigid-link", "q", "p"
            ),
            "joins prescribed node 'q' to fixed node 'p'",
            ["q", "p"],
        ),
        (  # a loop of links among free nodes: their forces are undetermined
            lambda n: (
                _held(n.fixed("p"))
                .mass("b", 10.0)
                .node("c")
                .add("l1", "rigid-link", "car", "b")
                .add("l2", "rigid-link", "b", "c")
                .add("l3", "rigid-link", "c", "car")
            ),
            "rigid link 'l3' closes a loop of rigid links through nodes 'car', 'b', 'c'",
            ["car", "b", "c"],
        ),
        (
            lambda n: (
                _held(n.fixed("p")).mass("b", 10.0, v0=3.0).add("l", "rigid-link", "car", "b")
            ),
            "node 'b' has v0 = 3 m/s, but the node 'car' that rigid links join it to moves at 10",
            ["b", "car"],
        ),
    ],
)
def test_links_that_cannot_be_contracted_are_refused_naming_the_nodes(build, message, nodes):
    net = build(netsim.Network("bad"))
    with pytest.raises(netsim.ReductionError, match=message) as err:
        netsim.assemble(net)
    assert err.value.nodes == nodes
    assert "\n" not in str(err.value)


class _Hysteretic(TwoNodeElement):
    """A spring with one internal state (its force, relaxing to k d): a stand-in for any
    element with internal states."""

    type_name = "test-hysteretic"
    parameters = ()
    deflection_dependent: ClassVar[bool] = True
    n_states: ClassVar[int] = 1

    def law(self, d, rate, z, t):
        return z[:, 0]

    def state_rate(self, x, v, z, t):
        return 1e3 * (1e5 * (self.A @ x)[:, None, :] - z)


def test_an_element_with_internal_states_on_a_following_node_is_refused():
    net = (
        netsim.Network()
        .mass("car", 873.0, v0=10.0)
        .mass("b", 10.0)
        .fixed("p")
        .add("l", "rigid-link", "car", "b")
        .add("h", _Hysteretic, "b", "p")
    )
    with pytest.raises(netsim.ReductionError, match="connect 'h' to 'car' instead"):
        netsim.assemble(net)


MODEL = """\
name: linked
nodes:
  car:   {mass: 873 kg, v0: 35 km/h}
  plate: {}
  joint: {}
  pole:  {fixed: true}
elements:
  link:   {type: rigid-link, from: car, to: plate}
  damper: {type: damper, from: plate, to: joint, c: 19546 N*s/m}
  crush:  {type: spring, from: joint, to: pole, k: 578171 N/m}
simulate: {t_end: 0.3 s, dt: 1 ms}
"""


def test_a_model_file_with_a_rigid_link_simulates(tmp_path, capsys):
    path = tmp_path / "model.yaml"
    path.write_text(MODEL)
    out = tmp_path / "out.csv"
    assert main(["simulate", str(path), "--out", str(out)]) == 0
    assert "link.f" in out.read_text().splitlines()[0].split(",")
    assert main(["validate", str(path)]) == 0
    assert "linked: plate" in capsys.readouterr().out


def test_a_rigid_link_that_closes_a_loop_with_the_ground_in_a_model_file(tmp_path, capsys):
    text = MODEL.replace("  pole:  {fixed: true}", "  pole:  {fixed: true}\n  wall:  {fixed: true}")
    text = text.replace(
        "simulate:", "  tie:    {type: rigid-link, from: pole, to: wall}\nsimulate:"
    )
    path = tmp_path / "model.yaml"
    path.write_text(textwrap.dedent(text))
    assert main(["simulate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"netsim: error: {path}:12 elements.tie: rigid link 'tie' joins fixed")
    assert "'pole'" in err and "'wall'" in err
