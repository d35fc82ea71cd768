"""Results of a run: arrays by name, the energy account, events, CSV/JSON/pandas output.

Names: ``t`` [s]; for every free or prescribed node ``NODE.x`` [m], ``NODE.v`` [m/s],
``NODE.a`` [m/s^2], and for a prescribed node ``NODE.f`` [N], the force its driver applies; for
every element ``ELEMENT.f`` [N] (compression positive) and, for two-node elements,
``ELEMENT.d`` [m] (``x_from - x_to``), then every other output its type declares
(``declared_outputs``: ``ELEMENT.mode``, ``ELEMENT.permanent_set``, ...).  Energies in J.
"""

from __future__ import annotations

import csv
import difflib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from netsim.errors import NetsimError
from netsim.events import NOISE, CrushHistory, Transition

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
    def check_target(ode: ReducedODE, target: str) -> None:
        """Raise a NetsimError unless ``target`` is a node or a two-node element (a crush)."""
        if target in ode.dae.node_index:
            return
        idx = _element_index(ode)
        if target in idx and idx[target][0].nodes.shape[1] == 2:
            return
        close = difflib.get_close_matches(target, [*ode.dae.node_names, *idx], n=1)
        hint = f"did you mean '{close[0]}'? " if close else ""
        two = [n for n, (g, _) in idx.items() if g.nodes.shape[1] == 2]
        raise NetsimError(
            f"max crush of '{target}': no such node or two-node element ({hint}"
            f"nodes: {', '.join(ode.dae.node_names)}; elements: {', '.join(two) or 'none'})"
        )

    def _motion(self):
        if self._full is None:
            x, v, a, z = self.ode.motion(np.array([self.t]), self.y[:, None])
            self._full = x[:, 0], v[:, 0], a[:, 0], z
        return self._full

    def rate(self, target: str) -> float:
        """Velocity of node ``target``, or deflection rate of two-node element ``target``."""
        index = self.ode.dae.node_index
        if target in index:
            i = index[target]
            r = self.ode.roles
            if i in r.inertial:  # cheap path: straight from the state vector
                return float(self.y[self.ode.layout.v_I][int(np.flatnonzero(r.inertial == i)[0])])
            return float(self._motion()[1][i])
        if self._index is None:
            self._index = _element_index(self.ode)
        g, k = self._index[target]
        v = self._motion()[1]
        return float(v[g.nodes[k, 0]] - v[g.nodes[k, 1]])

    def accel(self, node: str) -> float:
        """Acceleration [m/s^2] of ``node`` (exact for inertial nodes, cheap)."""
        r = self.ode.roles
        i = self.ode.dae.node_index[node]
        if i in r.inertial:
            F = self.ode.complete(np.array([self.t]), self.y[:, None])[3]
            return float(self.ode.accelerations(F)[int(np.flatnonzero(r.inertial == i)[0]), 0])
        return float(self._motion()[2][i])

    def __getitem__(self, key: str) -> float:
        name, _, q = key.rpartition(".")
        x, v, a, z = self._motion()
        index = self.ode.dae.node_index
        if name in index and q in ("x", "v", "a"):
            return float({"x": x, "v": v, "a": a}[q][index[name]])
        idx = _element_index(self.ode)
        if name in idx:
            g, k = idx[name]
            out = _group_outputs(
                self.ode, g, x[:, None], v[:, None], a[:, None], z, np.array([self.t])
            )
            if q in out:
                return float(np.asarray(out[q])[k, 0])
        raise KeyError(key)


def _evaluate(ode: ReducedODE, run: Any, free: np.ndarray):
    """(t, data, energies) of one segment: every output at its output times."""
    dae = ode.dae
    t, y = np.asarray(run.t, dtype=float), run.Y
    nt = len(t)
    cols: dict[str, list[np.ndarray]] = {}
    kin, stored = np.empty(nt), np.empty(nt)
    # Whole blocks of instants at a time; the block size bounds memory on big networks.
    step = max(1, 2_000_000 // max(dae.n_nodes, 1))
    for lo in range(0, max(nt, 1), step):
        sl = slice(lo, min(nt, lo + step))
        if run.motion is not None:
            x, v, a, z = (m[:, sl] for m in run.motion)
        else:
            x, v, a, z = ode.motion(t[sl], y[:, sl])
        kin[sl] = dae.kinetic_energy(v)
        stored[sl] = dae.stored_energy(x, z)
        for q, arr in (("x", x), ("v", v), ("a", a)):
            cols.setdefault(q, []).append(arr[free])
        for g in dae.groups:
            for q, vals in _group_outputs(ode, g, x, v, a, z, t[sl]).items():
                cols.setdefault(f"{id(g)}.{q}", []).append(vals)
        if dae.prescribed:  # the driver's reaction force on each prescribed node
            F = dae.forces(x, v, z, t[sl])
            for i in dae.prescribed:
                cols.setdefault(f"reaction.{i}", []).append(dae.mass[i] * a[i] - F[i])
    def joined(parts: list[np.ndarray]) -> np.ndarray:  # one block: no copy
        return parts[0] if len(parts) == 1 else np.hstack(parts)

    data: dict[str, np.ndarray] = {}
    for q in "xva":
        stack = joined(cols[q])
        for row, i in enumerate(free):
            data[f"{dae.node_names[i]}.{q}"] = stack[row]
    for i in dae.prescribed:
        data[f"{dae.node_names[i]}.f"] = joined(cols[f"reaction.{i}"])
    for g in dae.groups:
        for q in [o.name for o in g.declared_outputs]:
            if f"{id(g)}.{q}" in cols:
                stack = joined(cols[f"{id(g)}.{q}"])
                for k, name in enumerate(g.names):
                    data[f"{name}.{q}"] = stack[k]
    lay = ode.layout
    energy = {
        "kinetic": kin,
        "stored": stored,
        "dissipated": y[lay.E_dissipated].copy(),
        "source_work": y[lay.W_sources].copy(),
    }
    return t, data, energy


def _merge_crush(segments, t_end: float) -> dict[str, CrushHistory]:
    """One history per target over the whole run: every segment's peaks, the peaks at the
    switches between segments, and the run's two ends."""
    first = segments[0][1].crush
    if len(segments) == 1:  # the run's own histories (a thousand-mass chain has 1,000)
        return dict(first)
    out = {}
    for target in first:
        times, values = [], []
        for k, (ode, run, _) in enumerate(segments):
            h = run.crush[target]
            times.append(h.peak_times)
            values.append(h.peak_values)
            if run.switch and not _near(h.peak_times, run.stop[0], t_end):
                nxt = segments[k + 1][1].crush[target]
                if _near(nxt.peak_times, run.stop[0], t_end):
                    continue
                c, r, ab, aa = _crush_at_switch(ode, target, run.switch)
                eps = 1e-6 * t_end
                if r - eps * ab > 0 > r + eps * aa:  # the crush rate turns at the switch
                    times.append(np.array([run.stop[0]]))
                    values.append(np.array([c]))
        out[target] = CrushHistory(
            target,
            np.concatenate(times),
            np.concatenate(values),
            first[target].start,
            segments[-1][1].crush[target].end,
        )
    return out


def _near(times: np.ndarray, t: float, t_end: float) -> bool:
    return bool(np.any(np.abs(np.asarray(times) - t) <= 1e-9 * t_end))


def _crush_at_switch(ode, target: str, sw: dict[str, np.ndarray]):
    """(crush [m], its rate [m/s], rate's derivative before and after [m/s^2]) at a switch."""
    index = ode.dae.node_index
    if target in index:
        i = index[target]
        return sw["x"][i], sw["v"][i], sw["a_before"][i], sw["a_after"][i]
    g, k = _element_index(ode)[target]
    p, q = g.nodes[k, 0], g.nodes[k, 1]
    return tuple(sw[key][p] - sw[key][q] for key in ("x", "v", "a_before", "a_after"))


def _merge_rebounds(segments, data, t):
    """Every segment's rebounds, and the switches at which a decelerating mass stops
    decelerating for good: it separates (its acceleration goes to zero or beyond at the
    switch, as at the opening of a contact, where it never rises *through* zero)."""
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    if len(segments) == 1:  # no switches: the run's own rebounds
        return dict(segments[0][1].rebounds)
    nodes = {n for _, run, _ in segments for n in run.rebounds}
    empty = (np.zeros(0), np.zeros(0))
    for node in nodes:
        times = [run.rebounds.get(node, empty)[0] for _, run, _ in segments]
        values = [run.rebounds.get(node, empty)[1] for _, run, _ in segments]
        a = data.get(f"{node}.a")
        floor = NOISE * float(np.max(np.abs(a), initial=0.0)) if a is not None else 0.0
        for ode, run, _ in segments[:-1]:
            i = ode.dae.node_index[node]
            t_s = run.stop[0]
            before = np.flatnonzero((t < t_s) & (np.abs(a) > floor)) if a is not None else []
            decelerating = run.switch["a_before"][i] < -floor or (len(before) and a[before[-1]] < 0)
            if decelerating and run.switch["a_after"][i] >= -floor:
                times.append(np.array([t_s]))
                values.append(np.array([run.switch["v"][i]]))
        order = np.argsort(np.concatenate(times), kind="stable")
        out[node] = (np.concatenate(times)[order], np.concatenate(values)[order])
    return out


def _group_outputs(ode: ReducedODE, group: Any, x, v, a, z, t) -> dict[str, np.ndarray]:
    ode.dae.bind_links()  # a link's (or stuck friction's) force is that of the segment's modes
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
    source_work, constant in exact arithmetic) [J]; ``events``: event name -> times [s]
    (``crush_peak:TARGET``, ``rebound:NODE`` and the user's events); ``event_data``: for user
    events, every free node's ``NODE.x`` and ``NODE.v`` at each; ``crush``: target ->
    :class:`~netsim.events.CrushHistory`; ``masses``: names of the nodes that carry mass;
    ``transitions``: every change of an element's mode (:class:`~netsim.events.Transition`:
    time [s], element, old and new mode), in time order.
    """

    t: np.ndarray
    data: dict[str, np.ndarray]
    energy: dict[str, np.ndarray]
    events: dict[str, np.ndarray] = field(default_factory=dict)
    event_data: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    masses: list[str] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)
    crush: dict[str, CrushHistory] = field(default_factory=dict)
    rebounds: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    transitions: list[Transition] = field(default_factory=list)

    @classmethod
    def from_run(cls, ode: ReducedODE, run: Any, masses: list[str], **info: Any) -> Results:
        """Evaluate every output of ``ode`` at the run's output times.  ``run`` carries ``t``,
        the states ``Y``, optionally their exact ``motion`` (x, v, a, z), and the events."""
        return cls.from_segments([(ode, run, {})], masses, [], **info)

    @classmethod
    def from_segments(
        cls, segments: list, masses: list[str], transitions: list[Transition], **info: Any
    ) -> Results:
        """Assemble the results of a run made of segments ``(ode, run, held)``, one per
        combination of element modes (``held``: the modal groups' discrete state during the
        segment, by group id), in time order, and the ``transitions`` between them."""
        dae = segments[0][0].dae
        driven = np.zeros(dae.n_nodes, dtype=bool)
        driven[list(dae.prescribed)] = True
        free = np.flatnonzero(~dae.fixed | driven)
        parts = []
        given = {id(g): g.held for g in dae.modal_groups}
        try:
            for ode, run, held in segments:
                for g in ode.dae.modal_groups:
                    if id(g) in held:
                        g.held = {k: v.copy() for k, v in held[id(g)].items()}
                parts.append(_evaluate(ode, run, free))
        finally:  # leave the network in the modes it was given
            for g in dae.modal_groups:
                g.held = given[id(g)]
        if len(parts) == 1:  # one segment: its arrays are the run's
            t, data, energy = parts[0]
        else:
            t = np.concatenate([p[0] for p in parts])
            data = {k: np.concatenate([p[1][k] for p in parts]) for k in parts[0][1]}
            energy = {k: np.concatenate([p[2][k] for p in parts]) for k in parts[0][2]}
        energy["balance"] = (
            energy["kinetic"] + energy["stored"] + energy["dissipated"] - energy["source_work"]
        )
        crush = _merge_crush(segments, float(t[-1]) if len(t) else 1.0)
        rebounds = _merge_rebounds(segments, data, t)
        ev_t: dict[str, np.ndarray] = {}
        ev_data: dict[str, dict[str, np.ndarray]] = {}
        for target, hist in crush.items():
            ev_t[f"crush_peak:{target}"] = hist.peak_times
        for node, (times, _) in rebounds.items():
            ev_t[f"rebound:{node}"] = times
        for ode, run, _ in segments:
            for name, (te, ye) in run.user.items():
                te = np.asarray(te, dtype=float)
                ye = np.asarray(ye, dtype=float).reshape(ode.layout.size, -1)
                xe, ve = ode.motion(te, ye)[:2] if len(te) else (ye[:0], ye[:0])
                ev_t[name] = np.concatenate([ev_t.get(name, np.zeros(0)), te])
                mine = ev_data.setdefault(name, {})
                for i in free:
                    for q, arr in (("x", xe), ("v", ve)):
                        key = f"{dae.node_names[i]}.{q}"
                        val = arr[i] if len(te) else np.zeros(0)
                        mine[key] = np.concatenate([mine.get(key, np.zeros(0)), val])
        return cls(
            t,
            data,
            energy,
            ev_t,
            ev_data,
            list(masses),
            dict(info),
            crush,
            rebounds,
            list(transitions),
        )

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
    def energy_scale(self) -> float:
        """The largest energy present over the run [J]."""
        keys = ("kinetic", "stored", "source_work", "dissipated")
        return max([float(np.max(np.abs(self.energy[k]), initial=0.0)) for k in keys] + [1e-300])

    @property
    def energy_balance_error(self) -> float:
        """max |balance(t) - balance(0)| over the largest energy present [-]."""
        b = self.energy["balance"]
        if len(b) == 0:
            return 0.0
        return float(np.max(np.abs(b - b[0])) / self.energy_scale)

    def _history(self, target: str) -> CrushHistory:
        if target not in self.crush:
            known = ", ".join(self.crush) or "none"
            raise NetsimError(
                f"no crush located for '{target}' (located: {known}); "
                f"pass max_crush_of=['{target}'] to simulate"
            )
        return self.crush[target]

    def max_crush(self, target: str) -> tuple[float, float]:
        """(maximum crush [m], its time [s]) of ``target``: the LARGEST crush over the run.

        The crush of a node is its position x, of a two-node element its deflection d.  Every
        peak is located exactly (see :mod:`netsim.events`); the two ends of the run count too,
        so a crush still rising at the end reports its value there (``max_crush_at_end``).
        Peaks equal to 1e-9 (an undamped oscillation) count as one, the first.
        """
        value, time, _ = self._largest(target)
        return value, time

    def _largest(self, target: str) -> tuple[float, float, bool]:
        """``CrushHistory.largest`` of ``target``, found once: the summary, the key figures and
        a sweep's row ask each target for it three times (the maximum, whether it is the end,
        the rebound after it), a thousand targets in a big model."""
        history = self._history(target)
        memo = self.__dict__.setdefault("_largest_memo", {})
        found = memo.get(target)
        if found is None or found[0] is not history:  # (a history replaced since: again)
            found = memo[target] = (history, history.largest())
        return found[1]

    def max_crush_at_end(self, target: str) -> bool:
        """True when the largest crush is the run's last instant (it was still rising)."""
        return self._largest(target)[2]

    def first_peak(self, target: str) -> tuple[float, float]:
        """(crush [m], time [s]) of the first peak of ``target``'s crush (where its velocity or
        deflection rate first falls through zero); (nan, nan) when it never peaks."""
        return self._history(target).first_peak()

    def crush_peaks(self, target: str) -> tuple[np.ndarray, np.ndarray]:
        """(crush [m], times [s]) of every peak of ``target``'s crush."""
        h = self._history(target)
        return h.peak_values, h.peak_times

    def rebound(self, node: str) -> tuple[float, float]:
        """(rebound velocity [m/s], its time [s]) of mass ``node``: its velocity when its
        acceleration first rises through zero after the maximum crush (the separation point of
        the paper's section 3: relative acceleration zero, separation velocity at its largest).
        (nan, nan) when the run has no such instant."""
        _, t_m, at_end = self._largest(node)
        times, velocities = self.rebounds.get(node, (np.zeros(0), np.zeros(0)))
        later = np.flatnonzero(times > t_m)
        if at_end or len(later) == 0:
            return float("nan"), float("nan")
        return float(velocities[later[0]]), float(times[later[0]])

    def peak_decel(self, node: str) -> tuple[float, float]:
        """(peak deceleration [m/s^2], its time [s]) of ``node``: the largest ``-a`` (+x toward
        the obstacle, so a crash decelerates with a < 0) at the output times.  Sampled, not
        located between them: the output step bounds how much of a sharp peak is seen."""
        dec = -self[f"{node}.a"]
        if len(dec) == 0:
            return float("nan"), float("nan")
        i = int(np.argmax(dec))
        return float(dec[i]), float(self.t[i])

    def clip(self, node: str, duration: float = 3e-3) -> float:
        """The cumulative clip [m/s^2] of ``node``'s deceleration ``-a``: the level exceeded for
        ``duration`` [s] (default 3 ms) in total over the run, with ``-a`` linear between output
        times (the chest criterion of FMVSS 208 S6.6, "except for intervals whose cumulative
        duration is not more than 3 milliseconds").  nan when the run is shorter."""
        return self.clips([node], duration)[node]

    def clips(self, nodes: list[str], duration: float = 3e-3) -> dict[str, float]:
        """:meth:`clip` of every node in ``nodes`` at once."""
        if not nodes:
            return {}
        levels = cumulative_clip(self.t, -np.array([self[f"{n}.a"] for n in nodes]), duration)
        return dict(zip(nodes, map(float, levels)))

    def key_figures(self) -> dict[str, dict[str, float | None]]:
        """Per located crush: ``max_crush``, ``t_max_crush``, ``max_crush_at_end``,
        ``first_peak``, ``t_first_peak`` and, for masses, ``rebound_velocity``, ``t_rebound``,
        ``peak_decel``, ``t_peak_decel`` and ``clip_3ms`` (SI; None where the run has no such
        instant)."""

        def num(v: float) -> float | None:
            return None if not np.isfinite(v) else float(v)

        out: dict[str, dict[str, float | None]] = {}
        masses = set(self.masses)  # looked up per target: a list's lookups are O(n^2)
        clips = self.clips([m for m in self.crush if m in masses])
        for target in self.crush:
            C, t_m = self.max_crush(target)
            P, t_p = self.first_peak(target)
            row: dict[str, Any] = {
                "max_crush": num(C),
                "t_max_crush": num(t_m),
                "max_crush_at_end": self.max_crush_at_end(target),
                "first_peak": num(P),
                "t_first_peak": num(t_p),
            }
            if target in masses:
                v_r, t_r = self.rebound(target)
                d, t_d = self.peak_decel(target)
                row.update(
                    rebound_velocity=num(v_r),
                    t_rebound=num(t_r),
                    peak_decel=num(d),
                    t_peak_decel=num(t_d),
                    clip_3ms=num(clips[target]),
                )
            out[target] = row
        return out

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
            # what csv.writer writes for rows of repr(float(v)) (no cell needs quotes), a block
            # of rows at a time rather than a Python call per value
            for start in range(0, len(self.t), _CSV_BLOCK):
                block = np.array([c[start : start + _CSV_BLOCK] for c in cols], dtype=float)
                fh.write("".join(",".join(map(repr, row)) + "\r\n" for row in block.T.tolist()))

    def to_json(self, path: str | Path) -> None:
        """Write ``{"t": [...], NAME: [...], "energy": {...}, "events": {...}, "summary":
        {...}, "transitions": [...], "info": {...}}`` (``summary``: :meth:`key_figures`;
        ``transitions``: ``{"t", "element", "old_mode", "new_mode"}`` per mode change; ``info``:
        method, tolerances, warnings)."""
        out = {"t": self.t.tolist(), **{k: v.tolist() for k, v in self.data.items()}}
        out["energy"] = {k: v.tolist() for k, v in self.energy.items()}
        out["events"] = {k: np.asarray(v).tolist() for k, v in self.events.items()}
        out["summary"] = self.key_figures()
        out["transitions"] = [tr.as_dict() for tr in self.transitions]
        out["info"] = {k: v for k, v in self.info.items()}
        Path(path).write_text(json.dumps(out))


_CSV_BLOCK = 2000  # rows of the output converted at once by Results.to_csv


def cumulative_clip(t: np.ndarray, s: np.ndarray, duration: float) -> float | np.ndarray:
    """The level L that the signal ``s`` (linear between the samples at times ``t``) exceeds
    for a total time of ``duration``: the largest L with ``time(s >= L) >= duration``; nan
    when the record is shorter than ``duration``.  ``s`` (n,) or (k, n), k signals at once."""
    t, s = np.asarray(t, dtype=float), np.asarray(s, dtype=float)
    rows = np.atleast_2d(s)
    if len(t) < 2 or t[-1] - t[0] < duration:
        out = np.full(len(rows), np.nan)
        return float(out[0]) if s.ndim == 1 else out
    dt, lo, hi = (
        np.diff(t),
        np.minimum(rows[:, :-1], rows[:, 1:]),
        np.maximum(rows[:, :-1], rows[:, 1:]),
    )
    flat = hi == lo
    span = np.where(flat, 1.0, hi - lo)
    frac = np.empty_like(hi)  # one buffer for every evaluation: ~64 of them, each (k, n)

    def above(level: np.ndarray) -> np.ndarray:  # time with s >= level, per signal: decreasing
        level = level[:, None]
        np.subtract(hi, level, out=frac)
        np.divide(frac, span, out=frac)
        np.clip(frac, 0.0, 1.0, out=frac)
        np.copyto(frac, lo >= level, where=flat)  # a flat piece: all or nothing
        return frac @ dt

    a, b = rows.min(axis=1), rows.max(axis=1)  # above(a) = the record >= duration
    b_holds = above(b) >= duration  # a plateau at the maximum lasting the duration
    # The time above is linear between consecutive sample values (the knots) and jumps at
    # a flat piece's: find the knots the level lies between (a binary search, ~log2 n steps),
    # then the level on that line, then the last bit by bisecting the doubles' bit patterns
    # (their order) from a few ulps either side; about 20 evaluations where bisecting the
    # whole range took 64 (and halving the interval, up to 2,000 near zero).
    pick = np.arange(len(rows))
    knots = np.sort(rows, axis=1)
    i, j = np.zeros(len(rows), dtype=np.int64), np.full(len(rows), rows.shape[1] - 1)
    while np.any(j - i > 1):  # above(knots[i]) >= duration > above(knots[j])
        m = (i + j) // 2
        ok = above(knots[pick, m]) >= duration
        i, j = np.where(ok, m, i), np.where(ok, j, m)
    v_lo, v_hi = knots[pick, i], knots[pick, j]
    with np.errstate(all="ignore"):  # degenerate rows (constant, nan) fall back below
        p1, p2 = v_lo + (v_hi - v_lo) / 3, v_lo + (v_hi - v_lo) * (2 / 3)
        t1, t2 = above(p1), above(p2)
        guess = p1 + (duration - t1) * (p2 - p1) / (t2 - t1)
    guess = np.clip(np.where(np.isfinite(guess), guess, v_lo), v_lo, v_hi)
    k_lo, k_hi, k_guess = _float_key(v_lo), _float_key(v_hi), _float_key(guess)
    ka = np.maximum(k_guess - _ULPS, k_lo)
    kb = np.minimum(k_guess + _ULPS, k_hi)
    held = above(_key_float(ka)) >= duration
    missed = above(_key_float(kb)) < duration
    ka = np.where(held, ka, k_lo)  # the line missed (rounding, a jump): the knots' interval
    kb = np.where(missed, kb, k_hi)
    while True:
        mid = (ka >> 1) + (kb >> 1) + (ka & kb & 1)  # (ka + kb) // 2 without overflow
        if np.all((mid == ka) | (mid == kb)):
            break
        ok = above(_key_float(mid)) >= duration
        ka, kb = np.where(ok, mid, ka), np.where(ok, kb, mid)
    out = np.where(b_holds, b, _key_float(ka))
    out[np.isnan(a)] = np.nan
    return float(out[0]) if s.ndim == 1 else out


_ULPS = 1024  # the window around the line's level, in doubles: its rounding is a few of them
_MAGNITUDE = np.int64(0x7FFF_FFFF_FFFF_FFFF)


def _float_key(x: np.ndarray) -> np.ndarray:
    """int64 keys in the order of the doubles ``x`` (-0.0 and 0.0 alike, the key 0): the
    magnitude's bits, negated for a negative number."""
    bits = np.ascontiguousarray(x, dtype=np.float64).view(np.int64)
    magnitude = bits & _MAGNITUDE
    return np.where(bits < 0, -magnitude, magnitude)


def _key_float(key: np.ndarray) -> np.ndarray:
    """The doubles of :func:`_float_key`'s keys (the key 0: 0.0)."""
    bits = np.where(key < 0, (-key) | ~_MAGNITUDE, key)
    return bits.astype(np.int64).view(np.float64)
