"""Build a network in Python, simulate it, inspect it, and save it as a model file.

A hybrid pole-impact model (the paper's future work): a spring in parallel with a Maxwell
branch.  Usage: ``python examples/python_api.py [OUT.yaml]``.
"""

from __future__ import annotations

import sys

import netsim
from netsim import spec


def main(out: str = "hybrid-parallel-from-python.yaml") -> None:
    net = (
        netsim.Network("hybrid", "spring in parallel with a Maxwell branch")
        .mass("car", 873.0, v0=9.86)  # kg, m/s toward the pole
        .node("joint")  # zero-mass node between damper and spring
        .fixed("pole")
        .spring("spring", "car", "pole", k=2.0e5)  # N/m
        .damper("damper", "car", "joint", c=1.5e4)  # N s/m
        .spring("series_spring", "joint", "pole", k=6.0e5)
    )
    print(net, "edges:", sorted(net.graph.edges(keys=True)))
    res = netsim.simulate(net, 0.3, dt=1e-4)
    C, t_m = res.max_crush("car")
    v_r, _ = res.rebound("car")
    print(
        f"max crush {C:.4f} m at {t_m * 1e3:.1f} ms, rebound {v_r:.3f} m/s, "
        f"energy balance error {res.energy_balance_error:.1e}"
    )
    with open(out, "w") as fh:
        fh.write(spec.from_network(net, t_end=0.3, dt=1e-4).to_yaml())
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])
