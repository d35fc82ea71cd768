"""Reading acceleration pulses: CSV, NHTSA EV5 ASCII, ISO-MME (ISO/TS 13499).

A :class:`Pulse` holds time [s] and acceleration [m/s^2] in the vehicle's frame, +x forward (a
frontal crash decelerates: a < 0), time zero at first contact, plus what the file says about
the test (impact speed [m/s], mass [kg]).  netsim's +x toward the obstacle is the vehicle's
forward axis in a frontal test, so no sign changes.

pyisomme (PyPI) reads ISO-MME, but pins old numpy, scipy and pandas and pulls plotting and
reporting stacks; the layout is a ``Key :value`` header and one value per line, so a small
reader here is the better trade.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from netsim.errors import NetsimError

G = 9.80665  # m/s^2 per g
MIN_SAMPLES = 20


@dataclass
class Pulse:
    """A measured acceleration channel: ``t`` [s], ``a`` [m/s^2], and test facts."""

    t: np.ndarray
    a: np.ndarray
    source: str
    channel: str = ""
    v0: float | None = None  # impact speed from the file [m/s]
    mass: float | None = None  # test mass from the file [kg]
    info: dict[str, str] = field(default_factory=dict)

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])


def check_samples(t: np.ndarray, a: np.ndarray, source: str) -> None:
    """Refuse what would give a silent wrong answer: too short, NaN, unsorted, non-uniform."""
    if len(t) < MIN_SAMPLES:
        raise NetsimError(f"only {len(t)} samples; a pulse needs at least {MIN_SAMPLES}", source)
    bad = np.flatnonzero(~(np.isfinite(t) & np.isfinite(a)))
    if len(bad):
        raise NetsimError(
            f"{len(bad)} missing or non-finite value(s), first at sample {bad[0] + 1} "
            f"(t = {t[bad[0]]:g} s); fill or cut the gap before analysis",
            source,
        )
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise NetsimError(
            f"time is not increasing at sample {k + 2} (t = {t[k + 1]:g} s after {t[k]:g} s); "
            "sort the samples or remove duplicates",
            source,
        )
    dt = (t[-1] - t[0]) / (len(t) - 1)
    k = int(np.argmax(np.abs(steps - dt)))
    if abs(steps[k] - dt) > 1e-3 * dt:
        raise NetsimError(
            f"time is not uniformly sampled (step {steps[k]:g} s at sample {k + 2}, "
            f"mean {dt:g} s); "
            "filters need a uniform step: resample first",
            source,
        )


def _accel_factor(unit: str, source: str) -> float:
    u = unit.strip().lower().replace(" ", "").replace("'", "")
    if u in ("g", "gs", "g's"):
        return G
    if u in ("m/s2", "m/s^2", "m/s**2", "m/(s*s)", "m*s-2", "ms-2", "m/s²"):
        return 1.0
    raise NetsimError(f"unit '{unit}' is not an acceleration (use g or m/s2)", source)


def read_csv(
    path: Path, time_col: str | None, accel_col: str | None, accel_unit: str, time_unit: str | None
) -> Pulse:
    """A CSV with a header row; columns chosen by name (default: the first two)."""
    src = str(path)
    with open(path, newline="") as fh:
        lines = fh.read().splitlines()
    # "# key: value" comment lines carry the test's facts (v0, mass) and provenance
    meta = {
        k.strip().lstrip("#").strip().lower(): v.strip()
        for k, _, v in (
            ln.partition(":") for ln in lines if ln.lstrip().startswith("#") and ":" in ln
        )
    }
    rows = [
        r for r in csv.reader(ln for ln in lines if ln.strip() and not ln.lstrip().startswith("#"))
    ]
    if not rows:
        raise NetsimError("empty file", src)
    head = [h.strip() for h in rows[0]]

    def col(name: str | None, default: int, what: str) -> int:
        if name is None:
            return default
        if name not in head:
            raise NetsimError(f"no {what} column '{name}' (columns: {', '.join(head)})", src)
        return head.index(name)

    it, ia = col(time_col, 0, "time"), col(accel_col, 1, "acceleration")
    if max(it, ia) >= len(head):
        raise NetsimError("need a time and an acceleration column", src)
    try:
        data = np.array(
            [
                [
                    float(r[it]) if r[it].strip() else np.nan,
                    float(r[ia]) if r[ia].strip() else np.nan,
                ]
                for r in rows[1:]
            ]
        )
    except (ValueError, IndexError) as exc:
        raise NetsimError(f"non-numeric value: {exc}", src) from None
    data = data.reshape(-1, 2)
    tu = time_unit or ("ms" if "ms" in head[it].lower() else "s")
    if tu not in ("s", "ms"):
        raise NetsimError(f"time unit '{tu}': use s or ms", src)
    t = data[:, 0] * (1e-3 if tu == "ms" else 1.0)
    a = data[:, 1] * _accel_factor(accel_unit, src)
    check_samples(t, a, src)
    from netsim.units import to_si

    try:
        v0 = to_si(meta["v0"], "m/s") if "v0" in meta else None
        mass = to_si(meta["mass"], "kg") if "mass" in meta else None
    except NetsimError as exc:
        raise exc.located(f"{src} header comment") from None
    return Pulse(t, a, src, head[ia], v0, mass, meta)


def _ev5_header(path: Path) -> dict[str, list[list[str]]]:
    sections: dict[str, list[list[str]]] = {}
    current = None
    for line in path.read_text(errors="replace").splitlines():
        if line.startswith("-----"):
            current = line.strip("- ").upper()
            sections[current] = []
        elif current and line.strip():
            sections[current].append(line.split("|"))
    return sections


def read_ev5(path: Path, curve: int | None) -> Pulse:
    """NHTSA EV5 ASCII: ``path`` is the ``.EV5`` header or one curve file beside it."""
    src = str(path)
    if path.suffix.upper() == ".EV5":
        header = path
        if curve is None:
            raise NetsimError(
                "choose a curve with --curve N (see the INSTRUMENTATION section)", src
            )
    else:
        try:
            curve = int(path.suffix.lstrip(".")) if curve is None else curve
        except ValueError:
            raise NetsimError(
                "an EV5 curve file ends in its curve number, e.g. .093", src
            ) from None
        candidates = list(path.parent.glob(f"{path.stem}.[eE][vV]5"))
        header = candidates[0] if candidates else None
    sections = _ev5_header(header) if header else {}
    inst = {
        int(r[1]): r for r in sections.get("INSTRUMENTATION", []) if len(r) > 16 and r[1].isdigit()
    }
    if header and curve not in inst:
        raise NetsimError(
            f"no curve {curve} in {header.name} (curves: {min(inst)}..{max(inst)})", src
        )
    curve_file = path if header is None or path != header else None
    if curve_file is None:
        stem = header.stem
        matches = [
            p
            for p in header.parent.glob(f"{stem}.*")
            if p.suffix.lstrip(".").isdigit() and int(p.suffix.lstrip(".")) == curve
        ]
        if not matches:
            raise NetsimError(
                f"curve {curve} is listed but its file {stem}.{curve:03d} is missing", str(header)
            )
        curve_file = matches[0]
    try:
        data = np.loadtxt(curve_file, ndmin=2)
    except (OSError, ValueError) as exc:
        raise NetsimError(f"cannot read curve: {exc}", str(curve_file)) from None
    if data.shape[1] < 2:
        raise NetsimError("a curve file has two columns: time [s] and value", str(curve_file))
    row = inst.get(curve)
    unit = row[7] if row else "G'S"
    t, a = data[:, 0], data[:, 1] * _accel_factor(unit, str(curve_file))
    check_samples(t, a, str(curve_file))
    v0 = mass = None
    info: dict[str, str] = {}
    if row:
        info = {
            "sensor": row[2],
            "location": row[4],
            "axis": row[5],
            "unit": unit,
            "description": row[-1].strip(),
        }
        try:
            v0 = float(row[13]) / 3.6 or None  # INIVEL, km/h
        except ValueError:
            v0 = None
    vehicle = sections.get("VEHICLE", [])
    if vehicle and len(vehicle[0]) > 10:
        try:
            mass = float(vehicle[0][10])  # VEHTWT, kg
        except ValueError:
            mass = None
    return Pulse(t, a, str(curve_file), f"curve {curve}", v0, mass, info)


def _mme_header(lines: list[str]) -> tuple[dict[str, str], int]:
    head: dict[str, str] = {}
    for i, line in enumerate(lines):
        if ":" not in line[:40]:
            return head, i
        key, _, value = line.partition(":")
        head[key.strip()] = value.strip()
    return head, len(lines)


def read_isomme(path: Path, channel: str | None) -> Pulse:
    """ISO-MME: an ``.mme`` file, its ``Channel`` folder, or one channel file (``test.001``)."""
    src = str(path)
    if path.is_dir() or path.suffix.lower() in (".mme", ".chn"):
        folder = (
            path
            if path.is_dir()
            else (path.parent / "Channel" if path.suffix.lower() == ".mme" else path.parent)
        )
        if channel is None:
            raise NetsimError("choose a channel with --channel N or its code", src)
        chn = next(iter(folder.glob("*.chn")), None) or next(iter(folder.glob("*.CHN")), None)
        if chn is None:
            raise NetsimError(f"no channel list (.chn) in {folder}", src)
        names = {
            k.split()[-1]: v
            for k, v in _mme_header(chn.read_text().splitlines())[0].items()
            if k.startswith("Name of channel")
        }
        number = (
            channel
            if channel in names
            else next((n for n, code in names.items() if code == channel), None)
        )
        if number is None:
            raise NetsimError(f"no channel '{channel}' (channels 001..{len(names):03d})", str(chn))
        path = chn.with_suffix(f".{int(number):03d}")
        if not path.exists():
            raise NetsimError(f"channel {number} is listed but {path.name} is missing", str(chn))
    lines = path.read_text(errors="replace").splitlines()
    head, start = _mme_header(lines)
    try:
        dt = float(head["Sampling interval"])
        t0 = float(head["Time of first sample"])
    except (KeyError, ValueError):
        raise NetsimError(
            "missing 'Sampling interval' or 'Time of first sample'", str(path)
        ) from None
    try:
        values = np.array([float(v) for v in lines[start:] if v.strip()])
    except ValueError as exc:
        raise NetsimError(f"non-numeric value: {exc}", str(path)) from None
    unit = head.get("Unit", "")
    a = values * _accel_factor(unit, f"{path} (channel unit)")
    t = t0 + dt * np.arange(len(values))
    check_samples(t, a, str(path))
    v0 = None
    return Pulse(t, a, str(path), head.get("Channel code", path.name), v0, None, head)


def read_pulse(
    path: str | Path,
    *,
    time_col: str | None = None,
    accel_col: str | None = None,
    accel_unit: str = "g",
    time_unit: str | None = None,
    curve: int | None = None,
    channel: str | None = None,
) -> Pulse:
    """Read a pulse, choosing the reader from the file: EV5, ISO-MME or CSV."""
    p = Path(path)
    if not p.exists():
        raise NetsimError("no such file or folder", str(p))
    suffix = p.suffix.lower()
    if suffix == ".ev5" or (
        suffix.lstrip(".").isdigit() and list(p.parent.glob(f"{p.stem}.[eE][vV]5"))
    ):
        return read_ev5(p, curve)
    if (
        p.is_dir()
        or suffix in (".mme", ".chn")
        or (suffix.lstrip(".").isdigit() and p.parent.name == "Channel")
    ):
        return read_isomme(p, channel)
    return read_csv(p, time_col, accel_col, accel_unit, time_unit)
