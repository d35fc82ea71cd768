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
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from netsim.errors import NetsimError, warn
from netsim.textio import read_text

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


_G_UNITS = ("g", "gs", "g's", "gees")
_SI_UNITS = ("m/s2", "m/s^2", "m/s**2", "m/(s*s)", "m*s-2", "ms-2", "m/s²", "m/sec2", "m/sec^2")
# time units a column name may declare; "ms" alone in a name ("Adams export") decides nothing
_TIME_UNITS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "msec": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6}


def _accel_factor(unit: str, source: str) -> float:
    u = unit.strip().lower().replace(" ", "").replace("'", "")
    if u in ("g", "gs", "gees"):
        return G
    if u in _SI_UNITS:
        return 1.0
    raise NetsimError(f"unit '{unit}' is not an acceleration (use g or m/s2)", source)


def _declared_unit(name: str, units: tuple[str, ...] | dict[str, float]) -> str | None:
    """The unit a column name declares: in brackets or parentheses (``t [ms]``, ``Time (s)``,
    ``a (g)``), or as the suffix of a bare name (``time_ms``, ``a_g``); None when it says none."""
    norm = {u.replace("'", "").lower(): u for u in units}
    for text in re.findall(r"[\[(]\s*([^\[\]()]+?)\s*[\])]", name):
        key = text.replace(" ", "").replace("'", "").lower()
        if key in norm:
            return norm[key]
    bare = re.fullmatch(
        r"(?:t|time|a|acc|accel|acceleration)[ _-]+([a-z/^0-9*²']+)", name.strip().lower()
    )
    if bare and bare.group(1).replace("'", "") in norm:
        return norm[bare.group(1).replace("'", "")]
    return None


def _delimiter(lines: list[str]) -> str | None:
    """The field separator of data lines: ';' or tab where every line has one, else ',', or
    None (runs of spaces) where no line has any of the three."""
    for d in (";", "\t"):
        if all(d in ln for ln in lines):
            return d
    if not any("," in ln for ln in lines) and all(len(ln.split()) > 1 for ln in lines):
        return None
    return ","


_DELIMITER_NAMES = {",": "commas", ";": "semicolons", "\t": "tabs", None: "spaces"}


def _number(text: str, decimal_comma: bool) -> float:
    text = text.strip()
    if decimal_comma and "," in text and "." not in text:
        text = text.replace(",", ".")  # "0,0001;-1,5": a European decimal comma
    return float(text) if text else np.nan


def _is_number(text: str, decimal_comma: bool) -> bool:
    try:
        _number(text, decimal_comma)
    except ValueError:
        return False
    return bool(text.strip())


def read_csv(
    path: Path,
    time_col: str | None,
    accel_col: str | None,
    accel_unit: str | None,
    time_unit: str | None,
) -> Pulse:
    """A CSV of time and acceleration; columns chosen by name (default: the first two).

    The separator is found from the data (commas; semicolons or tabs, with a decimal point or
    a decimal comma; or spaces).  A first row of numbers is data, not a header: the columns are
    then the first two.  Units: ``accel_unit``/``time_unit`` when given, else the unit the
    column name declares (``a [m/s2]``, ``Time (ms)``, ``time_ms``), else g and s.
    ``# key: value`` comment lines give the test's facts (``v0``, ``mass``) and provenance.
    """
    src = str(path)
    lines = read_text(path, "pulse CSV").splitlines()
    meta = {
        k.strip().lstrip("#").strip().lower(): v.strip()
        for k, _, v in (
            ln.partition(":") for ln in lines if ln.lstrip().startswith("#") and ":" in ln
        )
    }
    body = [
        (i + 1, ln) for i, ln in enumerate(lines) if ln.strip() and not ln.lstrip().startswith("#")
    ]
    if not body:
        raise NetsimError("empty file: no header and no data rows", src)
    delim = _delimiter([ln for _, ln in body[:50]])
    decimal_comma = delim != ","
    if delim is None:
        rows = [ln.split() for _, ln in body]
    else:
        reader = csv.reader((ln for _, ln in body), delimiter=delim)
        try:
            rows = list(reader)
        except csv.Error as exc:  # e.g. a field beyond the csv module's 128 kB limit
            raise NetsimError(
                f"not readable as CSV: {exc}", f"{src}:{body[reader.line_num - 1][0]}"
            ) from None
    cells = [c for c in rows[0] if c.strip()]
    has_header = not (cells and all(_is_number(c, decimal_comma) for c in cells))
    if has_header:
        head = [h.strip() for h in rows[0]]
        data_rows, line_numbers = rows[1:], [n for n, _ in body[1:]]
    else:
        head = [f"column {i + 1}" for i in range(len(rows[0]))]
        data_rows, line_numbers = rows, [n for n, _ in body]
    if len(head) < 2:
        raise NetsimError(
            f"need a time and an acceleration column, found {len(head)} column(s) separated by "
            f"{_DELIMITER_NAMES[delim]} (netsim reads columns separated by commas, "
            "semicolons, tabs or spaces)",
            src,
        )

    def col(name: str | None, default: int, what: str) -> int:
        if name is None:
            return default
        if not has_header:
            raise NetsimError(
                f"no {what} column '{name}': the file has no header row (its first row is "
                "numbers); drop --time-col/--accel-col to read the first two columns, or add "
                "a header row",
                src,
            )
        if name not in head:
            raise NetsimError(f"no {what} column '{name}' (columns: {', '.join(head)})", src)
        return head.index(name)

    it, ia = col(time_col, 0, "time"), col(accel_col, 1, "acceleration")
    data = np.empty((len(data_rows), 2))
    for k, (row, line) in enumerate(zip(data_rows, line_numbers)):
        for j, c in enumerate((it, ia)):
            if c >= len(row):
                raise NetsimError(
                    f"{len(row)} value(s), but the {('time', 'acceleration')[j]} is in column "
                    f"{c + 1} (values separated by {_DELIMITER_NAMES[delim]})",
                    f"{src}:{line}",
                )
            try:
                data[k, j] = _number(row[c], decimal_comma)
            except ValueError:
                raise NetsimError(
                    f"'{row[c].strip()[:40]}' in column {c + 1} ({head[c]}) is not a number",
                    f"{src}:{line}",
                ) from None
    if time_unit is not None:
        tu = time_unit
        if tu not in _TIME_UNITS:
            raise NetsimError(f"time unit '{tu}': use s or ms", src)
    else:
        tu = _declared_unit(head[it], _TIME_UNITS) or "s"
    declared = _declared_unit(head[ia], _G_UNITS + _SI_UNITS)
    au = accel_unit or declared or "g"
    if accel_unit and declared and _accel_factor(declared, src) != _accel_factor(accel_unit, src):
        warn(
            f"{src}: column '{head[ia]}' says {declared}, read as {accel_unit} as "
            "--accel-unit asks; check which is right"
        )
    with np.errstate(over="ignore"):  # 1e308 g is not finite in m/s2: check_samples says so
        t = data[:, 0] * _TIME_UNITS[tu]
        a = data[:, 1] * _accel_factor(au, src)
    check_samples(t, a, src)
    from netsim.units import to_si

    try:
        v0 = to_si(meta["v0"], "m/s") if "v0" in meta else None
        mass = to_si(meta["mass"], "kg") if "mass" in meta else None
    except NetsimError as exc:
        raise exc.located(f"{src} header comment") from None
    for key, value, unit in (("v0", v0, "m/s"), ("mass", mass, "kg")):
        if value is not None and not value > 0:
            raise NetsimError(
                f"{key} must be > 0 {unit}, got {meta[key]} (delete the line if it is not known)",
                f"{src} header comment '# {key}'",
            )
    return Pulse(t, a, src, head[ia], v0, mass, meta)


def _ev5_header(path: Path) -> dict[str, list[list[str]]]:
    sections: dict[str, list[list[str]]] = {}
    current = None
    for line in read_text(path, "EV5 header").splitlines():
        if line.startswith("-----"):
            current = line.strip("- ").upper()
            sections[current] = []
        elif current and line.strip():
            sections[current].append(line.split("|"))
    return sections


def _read_columns(path: Path, what: str) -> np.ndarray:
    """Rows of whitespace-separated numbers (an EV5 curve file), shape (n, columns)."""
    rows = []
    for number, line in enumerate(read_text(path, what).splitlines(), 1):
        fields = line.split()
        if not fields:
            continue
        try:
            rows.append([float(v) for v in fields])
        except ValueError:
            raise NetsimError(
                f"'{line.strip()[:40]}' is not a row of numbers", f"{path}:{number}"
            ) from None
        if len(fields) != len(rows[0]):
            raise NetsimError(
                f"{len(fields)} value(s), the first row has {len(rows[0])}", f"{path}:{number}"
            )
    if not rows:
        raise NetsimError(f"empty {what}: no samples", str(path))
    return np.array(rows)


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
        candidates = sorted(path.parent.glob(f"{path.stem}.[eE][vV]5"))
        header = candidates[0] if candidates else None
    sections = _ev5_header(header) if header else {}
    inst = {
        int(r[1]): r for r in sections.get("INSTRUMENTATION", []) if len(r) > 16 and r[1].isdigit()
    }
    if header == path and not inst:
        what = "is empty" if "INSTRUMENTATION" in sections else "is missing"
        raise NetsimError(
            f"its INSTRUMENTATION section {what}, so no curve is listed; read a curve file "
            f"beside it instead (e.g. {path.stem}.001)",
            src,
        )
    if header == path and curve not in inst:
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
    data = _read_columns(curve_file, "EV5 curve file")
    if data.shape[1] < 2:
        raise NetsimError("a curve file has two columns: time [s] and value", str(curve_file))
    row = inst.get(curve)
    unit = row[7] if row else "G'S"
    with np.errstate(over="ignore"):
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
        v0 = _positive(row[13], 1 / 3.6)  # INIVEL, km/h; 0 means not recorded
    vehicle = sections.get("VEHICLE", [])
    if vehicle and len(vehicle[0]) > 10:
        mass = _positive(vehicle[0][10], 1.0)  # VEHTWT, kg; 0 means not recorded
    return Pulse(t, a, str(curve_file), f"curve {curve}", v0, mass, info)


def _positive(text: str, factor: float) -> float | None:
    """A header value times ``factor``, or None where it is missing, 0 or not a number."""
    try:
        value = float(text) * factor
    except ValueError:
        return None
    return value if np.isfinite(value) and value > 0 else None


def _mme_header(lines: list[str]) -> tuple[dict[str, str], int]:
    head: dict[str, str] = {}
    for i, line in enumerate(lines):
        if ":" not in line[:40]:
            return head, i
        key, _, value = line.partition(":")
        head[key.strip()] = value.strip()
    return head, len(lines)


def _mme_channels(chn: Path) -> dict[int, str]:
    """Channel number -> channel code from an ISO-MME ``.chn`` list."""
    lines = read_text(chn, "ISO-MME channel list").splitlines()
    names: dict[int, str] = {}
    for number, line in enumerate(lines[: _mme_header(lines)[1]], 1):
        key, _, code = line.partition(":")
        if not key.strip().startswith("Name of channel"):
            continue
        digits = key.split()[-1]
        if not digits.isdecimal() or not digits.isascii():
            raise NetsimError(
                f"channel number '{digits}' is not a number (write e.g. 'Name of channel 001')",
                f"{chn}:{number}",
            )
        names[int(digits)] = code.strip()
    return names


def read_isomme(path: Path, channel: str | None) -> Pulse:
    """ISO-MME: an ``.mme`` file, its ``Channel`` folder, or one channel file (``test.001``).

    ``channel`` is a channel number (``1`` or ``001``) or a channel code.
    """
    src = str(path)
    if path.is_dir() or path.suffix.lower() in (".mme", ".chn"):
        folder = (
            path
            if path.is_dir()
            else (path.parent / "Channel" if path.suffix.lower() == ".mme" else path.parent)
        )
        if channel is None:
            raise NetsimError("choose a channel with --channel N or its code", src)
        chn = next(iter(sorted(folder.glob("*.[cC][hH][nN]"))), None)
        if chn is None:
            raise NetsimError(f"no channel list (.chn) in {folder}", src)
        names = _mme_channels(chn)
        given = channel.strip()
        number = (
            int(given)
            if given.isdecimal() and given.isascii() and int(given) in names
            else next((n for n, code in names.items() if code == given), None)
        )
        if number is None:
            listed = f"{min(names):03d}..{max(names):03d}" if names else "none listed"
            raise NetsimError(f"no channel '{channel}' (channels {listed})", str(chn))
        path = chn.with_suffix(f".{number:03d}")
        if not path.exists():
            raise NetsimError(
                f"channel {number:03d} is listed but {path.name} is missing", str(chn)
            )
    lines = read_text(path, "ISO-MME channel file").splitlines()
    head, start = _mme_header(lines)
    try:
        dt = float(head["Sampling interval"])
        t0 = float(head["Time of first sample"])
    except (KeyError, ValueError):
        raise NetsimError(
            "missing 'Sampling interval' or 'Time of first sample'", str(path)
        ) from None
    if not (np.isfinite(dt) and dt > 0 and np.isfinite(t0)):
        raise NetsimError(
            f"'Sampling interval' must be a positive time in s and 'Time of first sample' "
            f"finite, got {dt:g} and {t0:g}",
            str(path),
        )
    values = []
    for number, line in enumerate(lines[start:], start + 1):
        if line.strip():
            try:
                values.append(float(line))
            except ValueError:
                raise NetsimError(
                    f"'{line.strip()[:40]}' is not a number", f"{path}:{number}"
                ) from None
    unit = head.get("Unit", "")
    with np.errstate(over="ignore"):
        a = np.array(values) * _accel_factor(unit, f"{path} (channel unit)")
        t = t0 + dt * np.arange(len(values))
    check_samples(t, a, str(path))
    v0 = None
    return Pulse(t, a, str(path), head.get("Channel code", path.name), v0, None, head)


def read_pulse(
    path: str | Path,
    *,
    time_col: str | None = None,
    accel_col: str | None = None,
    accel_unit: str | None = None,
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
