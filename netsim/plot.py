"""Figures: time histories with units on the axes, a legend, and the maximum crush marked."""

from __future__ import annotations

import csv
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from netsim.errors import NetsimError

UNITS = {
    "x": ("position", "m"),
    "v": ("velocity", "m/s"),
    "a": ("acceleration", "m/s$^2$"),
    "f": ("force", "N"),
    "d": ("deflection", "m"),
}


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of a results CSV (as written by ``netsim simulate`` or ``netsim pulse --out``).

    A unit in brackets ends a column name in a processed pulse (``t [s]``); it is dropped, so
    its columns are ``t``, ``a``, ``v`` and ``x`` as in simulation results.  Lines starting
    with ``#`` are comments.
    """
    from netsim.textio import read_text

    src = str(path)
    lines = read_text(path, "results CSV").splitlines()
    # "# ..." comment lines are skipped (blanked, so that line numbers stay right)
    reader = csv.reader("" if ln.lstrip().startswith("#") else ln for ln in lines)
    try:
        rows = [(n, r) for n, r in enumerate(reader, 1) if r]
    except csv.Error as exc:  # e.g. a field beyond the csv module's 128 kB limit
        raise NetsimError(f"not readable as CSV: {exc}", f"{src}:{reader.line_num}") from None
    if len(rows) < 2:
        raise NetsimError("a results CSV needs a header row and at least one data row", src)
    head = [re.sub(r"\s*\[[^\]]*\]$", "", h.strip()) for h in rows[0][1]]
    if len(set(head)) != len(head) or not all(head):
        raise NetsimError("the header row has an empty or repeated column name", f"{src}:1")
    data = np.empty((len(rows) - 1, len(head)))
    for k, (line, row) in enumerate(rows[1:]):
        if len(row) != len(head):
            raise NetsimError(
                f"{len(row)} value(s), the header has {len(head)} columns", f"{src}:{line}"
            )
        try:
            data[k] = [float(v) for v in row]
        except ValueError:
            bad = next(v for v in row if not _is_float(v))
            raise NetsimError(f"'{bad.strip()[:40]}' is not a number", f"{src}:{line}") from None
    return {name: data[:, i] for i, name in enumerate(head)}


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _figure():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update(
        {
            "font.size": 10,
            "axes.grid": True,
            "grid.alpha": 0.3,
            "savefig.dpi": 200,
            "savefig.bbox": "tight",
        }
    )
    return plt


def plot_columns(
    data: dict[str, np.ndarray],
    columns: Sequence[str],
    out: str | Path,
    title: str = "",
    source: str = "",
    marks: dict[str, tuple[float, float]] | None = None,
) -> None:
    """One panel per quantity kind (x, v, a, f, d), time in ms, maximum crush marked on ``.x``.

    ``marks``: column -> (time [s], value) of the maximum crush, as the run located it; columns
    without one are marked at their largest sample.
    """
    missing = [c for c in columns if c not in data]
    if missing:
        raise NetsimError(
            f"no column '{missing[0]}' (columns: {', '.join(k for k in data if k != 't')})", source
        )
    if "t" not in data:
        raise NetsimError("results have no 't' column", source)
    plt = _figure()
    kinds = list(dict.fromkeys(c.rpartition(".")[2] for c in columns))
    fig, axes = plt.subplots(
        len(kinds), 1, figsize=(6.4, 2.6 * len(kinds) + 0.6), sharex=True, squeeze=False
    )
    t_ms = data["t"] * 1e3
    for ax, kind in zip(axes[:, 0], kinds):
        what, unit = UNITS.get(kind, (kind, ""))
        for col in (c for c in columns if c.rpartition(".")[2] == kind):
            y = data[col]
            (line,) = ax.plot(t_ms, y, label=col, lw=1.4)
            if kind == "x" and len(y) > 2:
                if marks and col in marks:
                    tm, ym = marks[col][0] * 1e3, marks[col][1]
                else:
                    k = int(np.argmax(y))
                    tm, ym = t_ms[k], y[k]
                ax.plot(tm, ym, "o", color=line.get_color(), ms=5)
                ax.annotate(
                    f"max {ym:.3f} m at {tm:.1f} ms",
                    (tm, ym),
                    textcoords="offset points",
                    xytext=(6, -14),
                    fontsize=8,
                )
        ax.set_ylabel(f"{what} [{unit}]" if unit else what)
        ax.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("time [ms]")
    if title:
        axes[0, 0].set_title(title)
    fig.savefig(out)
    plt.close(fig)


def overlay(
    curves: Sequence[tuple[str, np.ndarray, np.ndarray]],
    out: str | Path,
    ylabel: str,
    title: str = "",
    mark_max: bool = True,
) -> None:
    """Several (label, t [s], y) curves on one axis, e.g. the paper's Figs. 13, 14 and 18."""
    plt = _figure()
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for label, t, y in curves:
        (line,) = ax.plot(np.asarray(t) * 1e3, y, label=label, lw=1.4)
        if mark_max and len(y) > 2:
            k = int(np.argmax(y))
            ax.plot(t[k] * 1e3, y[k], "o", color=line.get_color(), ms=4)
    ax.set_xlabel("time [ms]")
    ax.set_ylabel(ylabel)
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title)
    fig.savefig(out)
    plt.close(fig)


def plot_pulse(pulse, res, out: str | Path) -> None:
    """Acceleration (raw and processed), velocity and crush of an analysed pulse."""
    plt = _figure()
    fig, axes = plt.subplots(3, 1, figsize=(6.4, 7.4), sharex=True)
    t_ms = res.t * 1e3
    axes[0].plot(pulse.t * 1e3, pulse.a / 9.80665, lw=0.6, color="0.7", label="raw")
    axes[0].plot(t_ms, res.a / 9.80665, lw=1.3, label="processed")
    axes[0].set_ylabel("acceleration [g]")
    axes[1].plot(t_ms, res.v, lw=1.3)
    axes[1].axhline(0, color="0.5", lw=0.6)
    if np.isfinite(res.t_separation):
        axes[1].plot(
            res.t_separation * 1e3,
            res.rebound_velocity,
            "o",
            ms=5,
            label=f"rebound {res.rebound_velocity:.2f} m/s",
        )
    axes[1].set_ylabel("velocity [m/s]")
    axes[2].plot(t_ms, res.x, lw=1.3)
    axes[2].plot(
        res.t_max_crush * 1e3,
        res.max_crush,
        "o",
        ms=5,
        label=f"max crush {res.max_crush:.3f} m at {res.t_max_crush * 1e3:.1f} ms",
    )
    axes[2].set_ylabel("crush [m]")
    axes[2].set_xlabel("time [ms] (0: first contact)")
    for ax in axes:
        ax.legend(loc="best", fontsize=8)
    axes[0].set_title(f"{Path(pulse.source).name} {pulse.channel}")
    axes[2].set_xlim(t_ms[0], t_ms[-1])
    fig.savefig(out)
    plt.close(fig)


def plot_comparison(
    data, curves, t_end: float, out: str | Path, t_contact: float | None = None
) -> None:
    """The test's crush and acceleration with each model's (the paper's Fig. 18, two panels),
    over the whole record.  ``t_end`` [s]: the end of the rated interval (a dotted line when
    the record goes on after it); ``t_contact`` [s]: the end of the contact, shaded."""
    plt = _figure()
    fig, (ax_x, ax_a) = plt.subplots(2, 1, figsize=(6.4, 6.4), sharex=True)
    keep = data.t >= 0
    ax_x.plot(data.t[keep] * 1e3, data.x[keep], color="k", lw=2.2, label="test")
    ax_a.plot(data.t[keep] * 1e3, data.a[keep] / 9.80665, color="k", lw=2.2, label="test")
    for name, res, node in curves:
        ax_x.plot(res.t * 1e3, res[f"{node}.x"], lw=1.3, label=name)
        ax_a.plot(res.t * 1e3, res[f"{node}.a"] / 9.80665, lw=1.3, label=name)
    contact = t_end if t_contact is None else t_contact
    short = t_end < float(data.t[-1])  # the rated interval ends before the record
    for ax in (ax_x, ax_a):
        ax.axvspan(0, contact * 1e3, color="0.93", zorder=0)
        if short:
            ax.axvline(t_end * 1e3, color="0.4", lw=0.8, ls=":")
        ax.legend(loc="best", fontsize=7)
    ax_x.set_ylabel("crush [m]")
    ax_a.set_ylabel("acceleration [g]")
    rated = f"0-{t_end * 1e3:.1f} ms, dotted" if short else "the whole record"
    ax_a.set_xlabel(f"time [ms] (shaded: contact; rated: {rated})")
    fig.savefig(out)
    plt.close(fig)


def plot_crush_curve(curve, out: str | Path, title: str = "") -> None:
    """The measured force-crush loop: loading and unloading branches, and the linear unloading
    from the force at maximum crush with ``k_unload`` (the crush-spring's), crush in m."""
    plt = _figure()
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.plot(curve.loading.crush, curve.loading.force / 1e3, lw=1.4, label="loading")
    if len(curve.unloading.crush):
        ax.plot(curve.unloading.crush, curve.unloading.force / 1e3, lw=1.4, label="unloading")
    if np.isfinite(curve.k_unload):
        ax.plot(
            [curve.max_crush, curve.permanent_crush],
            [curve.f_max / 1e3, 0.0],
            "--",
            color="0.3",
            lw=1.1,
            label=f"linear unloading, k_unload {curve.k_unload / 1e3:.4g} kN/m",
        )
    ax.plot(
        curve.max_crush,
        curve.f_max / 1e3,
        "o",
        color="k",
        ms=4,
        label=f"max crush {curve.max_crush:.3f} m at {curve.t_max_crush * 1e3:.1f} ms",
    )
    ax.axhline(0, color="0.5", lw=0.6)
    ax.set_xlabel("crush [m]")
    ax.set_ylabel("force F = -m a [kN] (compression positive)")
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title)
    fig.savefig(out)
    plt.close(fig)
