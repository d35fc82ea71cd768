"""Results of a run: arrays by name, the energy account, events, CSV/JSON/pandas output.

Names: ``t`` [s]; for every free node ``NODE.x`` [m], ``NODE.v`` [m/s], ``NODE.a`` [m/s^2]; for
every element ``ELEMENT.f`` [N] (compression positive) and, for two-node elements,
``ELEMENT.d`` [m] (``x_from - x_to``).  Energies in J.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from netsim.errors import NetsimError

if TYPE_CHECKING:
    from netsim.reduce import ReducedODE


def _element_index(ode: ReducedODE) -> dict[str, tuple[Any, int]]:
    return {name: (g, k) for g in ode.dae.groups for k, name in enumerate(g.names)}


class Snapshot:
    """The network at one instant (t, y), for event functions: ``snap["car.x"]``."""

    def __init__(self, ode: ReducedODE, t: float, y: np.ndarray) -> None:
        self.ode, self.t, self.y = ode, t, y
        self._full = None
        self._index = None

    @staticmethod
    def check_name(ode: ReducedODE, event: Any) -> None:
        """Raise a NetsimError if a max-crush event names nothing in the network."""
        target = event.name.split(":", 1)[1] if event.name.startswith("max_crush:") else None
        if target is None or target in ode.dae.node_names:
            return
        idx = _element_index(ode)
        if target in idx and idx[target][0].nodes.shape[1] == 2:
            return
        raise NetsimError(
            f"max crush of '{target}': no such node or two-node element "
            f"(nodes: {', '.join(ode.dae.node_names)})"
        )

    def _motion(self):
        if self._full is None:
            x, v, a, z = self.ode.motion(np.array([self.t]), self.y[:, None])
            self._full = x[:, 0], v[:, 0], a[:, 0], z
        return self._full

    def rate(self, target: str) -> float:
        """Velocity of node ``target``, or deflection rate of two-node element ``target``."""
        names = self.ode.dae.node_names
        if target in names:
            i = names.index(target)
            r = self.ode.roles
            if i in r.inertial:  # cheap path: straight from the state vector
                return float(self.y[self.ode.nI + int(np.flatnonzero(r.inertial == i)[0])])
            return float(self._motion()[1][i])
        if self._index is None:
            self._index = _element_index(self.ode)
        g, k = self._index[target]
        v = self._motion()[1]
        return float(v[g.nodes[k, 0]] - v[g.nodes[k, 1]])

    def accel(self, node: str) -> float:
        """Acceleration [m/s^2] of ``node`` (exact for inertial nodes, cheap)."""
        r = self.ode.roles
        i = self.ode.dae.node_names.index(node)
        if i in r.inertial:
            F = self.ode.complete(np.array([self.t]), self.y[:, None])[3]
            return float(self.ode.accelerations(F)[int(np.flatnonzero(r.inertial == i)[0]), 0])
        return float(self._motion()[2][i])

    def __getitem__(self, key: str) -> float:
        name, _, q = key.rpartition(".")
        x, v, a, z = self._motion()
        names = self.ode.dae.node_names
        if name in names and q in ("x", "v", "a"):
            return float({"x": x, "v": v, "a": a}[q][names.index(name)])
        idx = _element_index(self.ode)
        if name in idx:
            g, k = idx[name]
            out = _group_outputs(
                self.ode, g, x[:, None], v[:, None], a[:, None], z, np.array([self.t])
            )
            if q in out:
                return float(np.asarray(out[q])[k, 0])
        raise KeyError(key)


def _group_outputs(ode: ReducedODE, group: Any, x, v, a, z, t) -> dict[str, np.ndarray]:
    for g, sl in ode.dae.element_slices:
        if g is group:
            zg = z[sl].reshape(len(g), g.n_states, x.shape[1])
            return {
                q: np.broadcast_to(val, (len(g), x.shape[1]))
                for q, val in g.outputs(x, v, a, zg, t).items()
            }
    raise KeyError(group)


@dataclass
class Results:
    """Time histories of a run.

    ``t`` [s]; ``data``: name -> array (see the module docstring); ``energy``: ``kinetic``,
    ``stored``, ``dissipated``, ``source_work`` and ``balance`` (kinetic + stored + dissipated -
    source_work, constant in exact arithmetic) [J]; ``events``: event name -> times [s];
    ``masses``: names of the nodes that carry mass.
    """

    t: np.ndarray
    data: dict[str, np.ndarray]
    energy: dict[str, np.ndarray]
    events: dict[str, np.ndarray] = field(default_factory=dict)
    event_data: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    masses: list[str] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_solution(
        cls,
        ode: ReducedODE,
        t: np.ndarray,
        y: np.ndarray,
        events: dict[str, tuple[np.ndarray, np.ndarray]],
        **info: Any,
    ) -> Results:
        """Evaluate every output of ``ode`` at the solver's (t, y); ``events``: name ->
        (times, states) as ``solve_ivp`` returns them."""
        dae, r = ode.dae, ode.roles
        free = np.sort(np.concatenate([r.inertial, r.zero_mass])).astype(int)
        t = np.asarray(t, dtype=float)
        nt = len(t)
        data: dict[str, np.ndarray] = {}
        cols: dict[str, list[np.ndarray]] = {}
        kin, stored = np.empty(nt), np.empty(nt)
        # Whole blocks of instants at a time; the block size bounds memory on big networks.
        step = max(1, 2_000_000 // max(dae.n_nodes, 1))
        for lo in range(0, nt, step):
            sl = slice(lo, min(nt, lo + step))
            x, v, a, z = ode.motion(t[sl], y[:, sl])
            kin[sl] = dae.kinetic_energy(v)
            stored[sl] = dae.stored_energy(x, z)
            for q, arr in (("x", x), ("v", v), ("a", a)):
                cols.setdefault(q, []).append(arr[free])
            for g in dae.groups:
                for q, vals in _group_outputs(ode, g, x, v, a, z, t[sl]).items():
                    cols.setdefault(f"{id(g)}.{q}", []).append(vals)
        node_arrays = {q: np.hstack(cols[q]) for q in "xva"}
        for row, i in enumerate(free):
            for q in "xva":
                data[f"{dae.node_names[i]}.{q}"] = node_arrays[q][row]
        for g in dae.groups:
            for q in ("f", "d"):
                if f"{id(g)}.{q}" in cols:
                    stack = np.hstack(cols[f"{id(g)}.{q}"])
                    for k, name in enumerate(g.names):
                        data[f"{name}.{q}"] = stack[k]
        diss, work = y[-2], y[-1]
        energy = {
            "kinetic": kin,
            "stored": stored,
            "dissipated": diss.copy(),
            "source_work": work.copy(),
        }
        energy["balance"] = kin + stored + diss - work
        masses = [dae.node_names[i] for i in r.inertial if dae.mass[i] > 0]
        ev_t, ev_data = {}, {}
        for name, (te, ye) in events.items():
            ev_t[name] = np.asarray(te, dtype=float)
            ye = np.asarray(ye, dtype=float).reshape(len(ev_t[name]), len(ode.y0)).T
            xe, ve = ode.motion(ev_t[name], ye)[:2]
            ev_data[name] = {
                f"{dae.node_names[i]}.{q}": arr[i]
                for i in free
                for q, arr in (("x", xe), ("v", ve))
            }
        return cls(np.asarray(t), data, energy, ev_t, ev_data, masses, dict(info))

    # -- access ---------------------------------------------------------------------------------
    def __getitem__(self, key: str) -> np.ndarray:
        if key == "t":
            return self.t
        try:
            return self.data[key]
        except KeyError:
            raise KeyError(f"no result '{key}' (have: {', '.join(self.data)})") from None

    @property
    def names(self) -> list[str]:
        return ["t", *self.data]

    @property
    def energy_balance_error(self) -> float:
        """max |balance(t) - balance(0)| over the largest energy present [-]."""
        b = self.energy["balance"]
        scale = max(
            np.max(np.abs(self.energy["kinetic"])),
            np.max(np.abs(self.energy["stored"])),
            np.max(np.abs(self.energy["source_work"])),
            np.max(np.abs(self.energy["dissipated"])),
            1e-300,
        )
        return float(np.max(np.abs(b - b[0])) / scale)

    def max_crush(self, node: str) -> tuple[float, float]:
        """(maximum crush [m], its time [s]) of ``node``: the first maximum of its position.

        Located exactly by the max-crush event when one was requested for ``node``, otherwise
        taken from the output samples.
        """
        name = f"max_crush:{node}"
        times = self.events.get(name)
        if times is not None and len(times):
            return float(self.event_data[name][f"{node}.x"][0]), float(times[0])
        x = self[f"{node}.x"]
        k = int(np.argmax(x))
        return float(x[k]), float(self.t[k])

    def rebound(self, node: str) -> tuple[float, float]:
        """(rebound velocity [m/s], its time [s]) of ``node``: its velocity when its
        acceleration first returns to zero after the maximum crush (the separation point of the
        paper's section 3: relative acceleration zero, separation velocity at its largest).
        (nan, nan) when the run has no such instant."""
        times = self.events.get(f"rebound:{node}")
        _, t_m = self.max_crush(node)
        if times is not None:
            for k, t in enumerate(times):
                if t > t_m:
                    return float(self.event_data[f"rebound:{node}"][f"{node}.v"][k]), float(t)
        return float("nan"), float("nan")

    def to_dataframe(self):
        """A pandas DataFrame with column ``t`` then every name (pandas must be installed)."""
        try:
            import pandas as pd
        except ImportError:
            raise NetsimError("to_dataframe needs pandas: pip install pandas") from None
        return pd.DataFrame({"t": self.t, **self.data})

    def to_csv(self, path: str | Path) -> None:
        """Write ``t`` and every named array, one row per output time, full precision."""
        names = self.names
        cols = [self[n] for n in names]
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(names)
            for row in zip(*cols):
                w.writerow([repr(float(v)) for v in row])

    def to_json(self, path: str | Path) -> None:
        """Write ``{"t": [...], NAME: [...], "energy": {...}, "events": {...}}``."""
        out = {"t": self.t.tolist(), **{k: v.tolist() for k, v in self.data.items()}}
        out["energy"] = {k: v.tolist() for k, v in self.energy.items()}
        out["events"] = {k: np.asarray(v).tolist() for k, v in self.events.items()}
        Path(path).write_text(json.dumps(out))
