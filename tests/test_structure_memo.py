"""Structural work remembered across runs (netsim.memo, issue 11: a sweep's variants share
their structure): a remembered run is the same run to the last bit, a refused structure is
refused every time, and only small networks, a few structures at a time, are remembered."""

import importlib
from pathlib import Path

import numpy as np
import pytest

import netsim
from netsim import memo, spec, structure
from netsim.sweeps import run_variant

# the modules (netsim.assemble and netsim.reduce are also the names of their functions)
assemble = importlib.import_module("netsim.assemble")
reduce_module = importlib.import_module("netsim.reduce")

MAXWELL = Path(__file__).resolve().parents[1] / "models" / "maxwell.yaml"


def forget_everything() -> None:
    for m in (assemble._STRUCTURES, structure._ACCEPTED, reduce_module._SELECTIONS):
        m._values.clear()


def run(k: float) -> netsim.Results:
    model = spec.load(MAXWELL).with_overrides([f"elements.spring.k={k!r}"])
    net = model.network()
    return netsim.simulate(net, **model.run_settings(net=net))


def same(a: netsim.Results, b: netsim.Results) -> bool:
    """Every output, energy and event of the two runs, bit for bit."""
    return (
        np.array_equal(a.t, b.t)
        and a.data.keys() == b.data.keys()
        and all(np.array_equal(a.data[k], b.data[k]) for k in a.data)
        and all(np.array_equal(a.energy[k], b.energy[k]) for k in a.energy)
        and a.events.keys() == b.events.keys()
        and all(np.array_equal(a.events[k], b.events[k]) for k in a.events)
    )


def test_a_remembered_structure_gives_the_same_run_to_the_last_bit():
    forget_everything()
    cold = run(500000.0)
    assert len(assemble._STRUCTURES._values) and len(structure._ACCEPTED._values)
    run(612345.0)  # another variant: the same structure, remembered
    warm = run(500000.0)
    assert same(cold, warm)
    forget_everything()
    assert same(cold, run(500000.0))


def test_sweep_rows_do_not_depend_on_what_ran_before():
    """A variant's row is the same whether its structure was remembered from other variants
    or worked out for it alone."""
    model = spec.load(MAXWELL)
    masses = ["car"]
    forget_everything()
    alone = run_variant(model, ["elements.spring.k"], [456789.0], masses)
    for k in np.linspace(4e5, 7e5, 5):
        run_variant(model, ["elements.spring.k"], [k], masses)
    after = run_variant(model, ["elements.spring.k"], [456789.0], masses)
    assert [repr(c) for c in alone] == [repr(c) for c in after]


def test_a_refused_structure_is_refused_every_time():
    net = (
        netsim.Network("bare")
        .mass("car", 100.0, v0=1.0)
        .node("joint")
        .fixed("wall")
        .spring("s", "car", "wall", 1e4)
    )
    for _ in range(2):  # the zero-mass joint has nothing attached: never accepted
        with pytest.raises(netsim.ReductionError, match="joint"):
            netsim.reduce(netsim.assemble(net))


def test_only_small_networks_and_a_few_structures_are_remembered():
    m = memo.StructureMemo()
    calls = []

    def compute(k):
        calls.append(k)
        return k

    for k in range(memo.MEMO_SIZE + 5):
        assert m(10, lambda k=k: k, lambda k=k: compute(k)) == k
    assert len(m._values) == memo.MEMO_SIZE  # the oldest forgotten
    m(10, lambda: memo.MEMO_SIZE + 4, lambda: compute(-1))  # the newest: remembered
    assert -1 not in calls
    m(10, lambda: 0, lambda: compute(0))  # the oldest: forgotten, computed again
    assert calls.count(0) == 2
    keys = []
    m(memo.MEMO_NODES + 1, lambda: keys.append(1), lambda: compute("big"))
    assert keys == [] and "big" not in m._values.values()  # a big network: no key, no memo
