"""The ``netsim`` command line.  Every user error is one line on stderr and exit status 2."""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import stat
import sys
import tempfile
import threading
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

from netsim.errors import NetsimError, NetsimWarning

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as a shell reports a process stopped by Ctrl-C
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what `set -o pipefail` sees from `yes | head -1`
RESULT_SUFFIXES = (".csv", ".json")
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")
# the processed pulse CSV: SI units in brackets, which `netsim plot` and `netsim pulse` read
PULSE_CSV_HEADER = ("t [s]", "a [m/s2]", "v [m/s]", "x [m]")


def _or(choices: tuple[str, ...]) -> str:
    return ", ".join(choices[:-1]) + " or " + choices[-1] if len(choices) > 1 else choices[0]


def _check_output(
    path: str | None, force: bool, suffixes: tuple[str, ...] | None = None, option: str = ""
) -> None:
    """Refuse, before any work is done, an output that cannot be written or must not be.

    ``suffixes``: the file types the output may have (lower case, with the dot); ``option``:
    the command-line option that names it, for the message.  Regular files are replaced (with
    ``force``); character devices such as ``/dev/null`` are written in place; folders, FIFOs,
    sockets and block devices are refused.
    """
    if not path:
        return
    label = f"{option} '{path}'" if option else f"'{path}'"
    p = Path(path)
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise NetsimError(f"{label}: write {_or(suffixes)}")
    try:
        st = os.stat(p)  # follows a symlink: its target is what gets written
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise NetsimError(f"cannot write {label}: {exc.strerror}") from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise NetsimError(f"{label} is a folder; give a file name (e.g. inside it)")
        if not force:
            raise NetsimError(
                f"'{path}' exists; pass --force to overwrite it, or choose another name"
            )
        if stat.S_ISCHR(st.st_mode):
            if not os.access(p, os.W_OK):
                raise NetsimError(f"cannot write {label}: no permission to write the device")
            return
        if not stat.S_ISREG(st.st_mode):
            raise NetsimError(
                f"{label} is a {_file_kind(st.st_mode)}; netsim replaces only regular files "
                "(or writes a character device such as /dev/null): choose another name"
            )
        folder = Path(os.path.realpath(p)).parent
    else:
        folder = p.parent
    if not folder.is_dir():
        raise NetsimError(f"cannot write {label}: folder '{folder}' does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise NetsimError(f"cannot write {label}: no permission to write in folder '{folder}'")
    # permissions do not tell everything (root, read-only mounts, /proc): try it
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=f".{p.name}.", suffix=".probe")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise NetsimError(f"cannot write {label}: {exc.strerror}") from None


def _file_kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "socket"
    if stat.S_ISBLK(mode):
        return "block device"
    return "special file"


def _write_atomic(path: str, write: Callable[[str], None]) -> None:
    """Write through a temporary file so a failed run never leaves a half-written output.

    ``write(name)`` writes the whole output to the file ``name``.  A regular file that is
    replaced keeps its permission bits; a character device (``/dev/null``) is written in place,
    as there is nothing to replace; any other special file is refused.  An OS error (disk full,
    read-only folder) becomes a one-line NetsimError, and no temporary file is left behind.
    """
    try:
        st = os.stat(path)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise NetsimError(f"cannot write '{path}': {exc.strerror}") from None
    if st is not None and stat.S_ISCHR(st.st_mode):
        try:
            write(path)
        except OSError as exc:
            raise NetsimError(f"cannot write '{path}': {exc.strerror or exc}") from None
        return
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise NetsimError(f"'{path}' is a {_file_kind(st.st_mode)}; netsim replaces only files")
    target = Path(os.path.realpath(path))  # through a symlink: replace the file it points to
    if not target.parent.exists():
        raise NetsimError(f"cannot write '{path}': folder '{target.parent}' does not exist")
    if st is not None:
        mode = stat.S_IMODE(st.st_mode)
    else:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask  # mkstemp's 0600 would make a new output private
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(
            dir=target.parent, prefix=f".{target.name}.", suffix=target.suffix
        )
        os.close(fd)
        os.chmod(tmp, mode)
        write(tmp)
        os.replace(tmp, target)
        tmp = None
    except OSError as exc:
        raise NetsimError(f"cannot write '{path}': {exc.strerror or exc}") from None
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)


def _progress(t_end: float):
    """A tqdm bar over simulated time on a terminal; nothing when piped."""
    if not sys.stderr.isatty():
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=1000, desc="simulating", unit="‰", leave=False, file=sys.stderr)

    def update(t: float) -> None:
        n = min(1000, int(1000 * t / t_end))
        if n > bar.n:
            bar.update(n - bar.n)

    return update, bar.close


# -- simulate -----------------------------------------------------------------------------------
def cmd_simulate(args: argparse.Namespace) -> int:
    from netsim import spec
    from netsim.solve import simulate

    _check_output(args.out, args.force, RESULT_SUFFIXES, "--out")
    _check_output(args.plot, args.force, FIGURE_SUFFIXES, "--plot")
    model = spec.load(args.model)
    if args.set:
        model = model.with_overrides(args.set)
    net = model.network()
    given = {"t_end": args.t_end, "method": args.method, "rtol": args.rtol, "atol": args.atol}
    settings = model.run_settings(
        {k: v for k, v in given.items() if v is not None}, net=net, max_rows=args.max_rows
    )
    update, close = _progress(settings["t_end"])
    try:
        res = simulate(net, progress=update, max_rows=args.max_rows, **settings)
    finally:
        close()
    print(summary(model.spec.name, net, res))
    if args.out:
        writer = res.to_json if args.out.lower().endswith(".json") else res.to_csv
        _write_atomic(args.out, writer)
        print(f"wrote {args.out} ({len(res.t)} rows, {len(res.names)} columns)")
    if args.plot:
        from netsim.plot import plot_columns

        cols = [f"{m}.{q}" for q in "xva" for m in res.masses]
        data = {"t": res.t, **res.data}
        marks = {f"{m}.x": res.max_crush(m)[::-1] for m in res.masses if m in res.crush}
        _write_atomic(
            args.plot, lambda p: plot_columns(data, cols, p, title=model.spec.name, marks=marks)
        )
        print(f"wrote {args.plot}")
    return 0


def cmd_linearize(args: argparse.Namespace) -> int:
    from netsim import spec
    from netsim.linearization import linearize

    model = spec.load(args.model)
    if args.set:
        model = model.with_overrides(args.set)
    lin = linearize(model)
    print(json.dumps(lin.as_dict(), indent=2) if args.json else lin.report())
    return 0


MAX_TRANSITIONS_SHOWN = 50
# rows of each table of the summary: a chain of 10,000 masses would print 20,000 lines (and
# take a third of its run to format them); --out has every one (see _more)
MAX_ROWS_SHOWN = 100
G = 9.80665  # standard gravity [m/s^2]: decelerations print in g


def summary(name: str, net, res) -> str:
    """The table ``netsim simulate`` prints for every mass: the maximum (largest) crush and its
    time, the first peak and its time, the rebound velocity and its time; for every mass and
    driven node the peak deceleration (sampled) and the 3 ms cumulative clip (each table its
    first ``MAX_ROWS_SHOWN`` rows, then how many more there are); then the mode
    transitions (time, element, old and new mode), the energy balance, and the solver's
    warnings and fallbacks."""
    lines = [
        f"{name}: {len(net.nodes)} nodes, {len(net.elements)} elements, "
        f"method {res.info.get('method')}"
        + (f" ({res.info['method_reason']})" if "method_reason" in res.info else "")
        + f", t_end {res.t[-1]:g} s",
    ]
    if res.crush:  # none in a component test, where a driven node is all that moves
        lines.append(
            f"{'crush of':<12}{'max crush [m]':>15}{'at [ms]':>10}{'first peak [m]':>16}"
            f"{'at [ms]':>10}{'rebound v [m/s]':>17}{'at [ms]':>10}"
        )

    def num(value: float, fmt: str, scale: float = 1.0) -> str:
        if math.isnan(value):
            return "-"
        text = format(value * scale, fmt)
        # a node that never decelerates: 0.000, not -0.000
        return text[1:] if text.startswith("-") and float(text) == 0 else text

    # masses first, then the elements whose deflection was asked for (simulate.max_crush); a
    # set: a list's lookups made the table of 10,000 masses take seconds
    masses = set(res.masses)
    crushes = sorted(res.crush, key=lambda target: target not in masses)
    for m in crushes[:MAX_ROWS_SHOWN]:
        C, t_m = res.max_crush(m)
        P, t_p = res.first_peak(m)
        v_r, t_r = res.rebound(m) if m in masses else (math.nan, math.nan)
        lines.append(
            f"{m:<12}{C:>15.6f}{t_m * 1e3:>10.2f}{num(P, '.6f'):>16}{num(t_p, '.2f', 1e3):>10}"
            f"{num(v_r, '.4f'):>17}{num(t_r, '.2f', 1e3):>10}"
            + ("   (still rising at the end of the run)" if res.max_crush_at_end(m) else "")
        )
    lines += _more(len(crushes))
    driven = [n for n, nd in net.nodes.items() if nd.prescribed is not None]
    decel = [m for m in (*res.masses, *driven) if f"{m}.a" in res.data]
    if decel:
        lines.append(f"{'node':<12}{'peak decel [g]':>15}{'at [ms]':>10}{'3 ms clip [g]':>15}")
        clips = res.clips(decel[:MAX_ROWS_SHOWN])
        for m in decel[:MAX_ROWS_SHOWN]:
            d, t_d = res.peak_decel(m)
            lines.append(
                f"{m:<12}{num(d, '.3f', 1 / G):>15}{num(t_d, '.2f', 1e3):>10}"
                f"{num(clips[m], '.3f', 1 / G):>15}"
            )
        lines += _more(len(decel), "every node's acceleration in --out FILE.csv|FILE.json")
    if res.transitions:
        lines.append(f"{len(res.transitions)} mode transition(s):")
        lines.append(f"  {'t [ms]':>12}  {'element':<16}{'old mode':<14}new mode")
        shown = res.transitions[:MAX_TRANSITIONS_SHOWN]
        for tr in shown:
            lines.append(f"  {tr.time * 1e3:>12.6f}  {tr.element:<16}{tr.old:<14}{tr.new}")
        if len(res.transitions) > len(shown):
            lines.append(
                f"  ... and {len(res.transitions) - len(shown)} more (all of them in --out "
                "FILE.json, key transitions)"
            )
    lines.append(f"energy balance error: {res.energy_balance_error:.2e} (relative)")
    if "fallback" in res.info:
        lines.append(f"note: {res.info['fallback']}")
    for w in res.info.get("warnings", []):
        lines.append(f"warning: {w}")
    return "\n".join(lines)


def _more(rows: int, where: str = "all of them in --out FILE.json, key summary") -> list[str]:
    """The line that says how many rows of a table the summary left out (and ``where`` they
    are), if any."""
    if rows <= MAX_ROWS_SHOWN:
        return []
    return [f"... and {rows - MAX_ROWS_SHOWN:,} more ({where})"]


# -- check ---------------------------------------------------------------------------------------
def cmd_check(args: argparse.Namespace) -> int:
    from netsim import paper_check

    table = paper_check.rows(args.method)
    bad = paper_check.failures(table)
    if args.json:
        print(json.dumps([r.as_dict() for r in table], indent=2))
    else:
        print("Reproduction of the reference paper (lumped-vehicle-impact-2011)")
        print(paper_check.format_table(table))
        verdict = (
            "all simulations match their closed forms"
            if not bad
            else (f"{len(bad)} simulation(s) depart from their closed forms")
        )
        print(f"\n{verdict} (tolerance {paper_check.SIM_TOL:g} relative)")
    return 1 if bad else 0


# -- elements, validate, schema, plot ----------------------------------------------------------
def cmd_elements(args: argparse.Namespace) -> int:
    from netsim.elements import element_types

    for name, cls in element_types().items():
        doc = (cls.__doc__ or "").strip().split("\n")[0]
        print(f"{name}  (ports: {', '.join(cls.ports)})  {doc}")
        for p in cls.parameters:
            default = "required" if p.default is None else f"default {p.default:g}"
            print(f"    {p.name:<8} [{p.unit or '-'}]  {p.description}; {default}")
        if cls.modes:
            print(f"    modes: {', '.join(cls.modes)}")
        outputs = ", ".join(f"{o.name} [{o.unit or '-'}]" for o in cls.declared_outputs)
        print(f"    outputs: {outputs}")
        if cls.declared_states:
            states = ", ".join(f"{o.name} [{o.unit or '-'}]" for o in cls.declared_states)
            print(f"    internal states: {states}")
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from netsim import spec
    from netsim.assemble import assemble
    from netsim.reduce import reduce

    model = spec.load(args.model)
    net = model.network()
    model.run_settings(net=net, max_rows=args.max_rows)
    ode = reduce(assemble(net))
    r, names = ode.roles, ode.dae.node_names
    roles = ", ".join(
        f"{label}: {', '.join(names[i] for i in idx)}"
        for label, idx in (
            ("inertial", r.inertial),
            ("first-order", r.first_order),
            ("algebraic", r.algebraic),
            ("fixed", r.fixed),
            ("linked", r.linked),
        )
        if len(idx)
    )
    print(f"{args.model}: ok ({len(names)} nodes, {ode.layout.energies.start} states; {roles})")
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    from netsim.schema import json_schema

    print(json.dumps(json_schema(), indent=2))
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from netsim.plot import plot_columns, read_csv

    out = args.out or str(Path(args.results).with_suffix(".png"))
    _check_output(out, args.force, FIGURE_SUFFIXES, "--out")
    data = read_csv(args.results)
    cols = [c.strip() for c in args.y.split(",") if c.strip()]
    _write_atomic(out, lambda p: plot_columns(data, cols, p, source=args.results))
    print(f"wrote {out}")
    return 0


# -- pulse -----------------------------------------------------------------------------------------
def _cfc_class(text: str) -> int:
    """``--cfc``: one of the standards' channel frequency classes, nothing else."""
    from netsim.pulse.filters import CLASSES

    try:
        cfc = int(text)
    except ValueError:
        cfc = None
    if cfc not in CLASSES:
        raise argparse.ArgumentTypeError(
            f"CFC {text} is not a channel class of SAE J211 / ISO 6487: choose "
            f"{_or(tuple(map(str, CLASSES)))} (for another corner frequency use --butter ORDER,HZ)"
        )
    return cfc


# fit's options that belong to one --data file (each file's own reading of its channel, its
# node and weight); the filter, the standard and --v0 apply to every file
PER_FILE = (
    "time_col",
    "accel_col",
    "accel_unit",
    "time_unit",
    "curve",
    "channel",
    "node",
    "weight",
)


class _InOrder(argparse.Action):
    """Stores an option as argparse does and records it in command-line order in
    ``namespace.in_order``, so that an option can be told which ``--data`` it follows."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        setattr(namespace, self.dest, values)
        namespace.in_order = [*(getattr(namespace, "in_order", None) or []), (self.dest, values)]


def add_data_options(p: argparse.ArgumentParser, per_file: bool = False) -> None:
    """The options that read and filter a pulse; ``per_file``: fit's, whose PER_FILE options
    are also recorded in order (:func:`_data_files`)."""
    each = {"action": _InOrder} if per_file else {}
    p.add_argument("--time-col", help="CSV: name of the time column (default: first)", **each)
    p.add_argument(
        "--accel-col", help="CSV: name of the acceleration column (default: second)", **each
    )
    p.add_argument(
        "--accel-unit",
        help="CSV: g or m/s2 (default: the column name's unit, e.g. 'a [m/s2]', else g)",
        **each,
    )
    p.add_argument(
        "--time-unit",
        choices=["s", "ms"],
        help="CSV: time unit (default: the column name's, e.g. 't [ms]' or 'time_ms', else s)",
        **each,
    )
    p.add_argument("--curve", type=int, help="EV5: curve number", **each)
    p.add_argument("--channel", help="ISO-MME: channel number or code", **each)
    p.add_argument(
        "--v0",
        help="impact speed, e.g. 9.86 or '35 km/h' (default: from the file, "
        "else estimated from the pulse)",
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--cfc", type=_cfc_class, help="SAE J211 / ISO 6487 channel class: 60, 180, 600, 1000"
    )
    g.add_argument(
        "--butter",
        type=_butter_text,
        help="zero-phase Butterworth ORDER,HZ, e.g. 3,300 (the paper's); order 1 to 12",
    )
    p.add_argument(
        "--standard",
        default="J211",
        choices=["J211", "ISO6487"],
        help="CFC design-frequency factor (default J211)",
    )


def _butter_text(text: str) -> str:
    """``--butter ORDER,HZ``, checked when the command line is read (the text is kept)."""
    _butter_numbers(text)
    return text


def _butter_numbers(text: str) -> tuple[int, float]:
    from netsim.pulse.filters import MAX_ORDER

    order, _, hz = text.partition(",")
    try:
        n, f = int(order), float(hz)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"'{text}': write ORDER,HZ, e.g. 3,300 (or leave --butter out: no filter)"
        ) from None
    if not 1 <= n <= MAX_ORDER or not (math.isfinite(f) and f > 0):
        raise argparse.ArgumentTypeError(
            f"'{text}': the order must be 1 to {MAX_ORDER} and the cut-off a "
            "positive frequency in Hz, e.g. 3,300"
        )
    return n, f


def _positive_option(text: str, unit: str, option: str) -> float:
    """A quantity option (``--v0 '35 km/h'``, ``--mass 1719``) in SI, refused unless > 0."""
    from netsim.units import to_si

    try:
        value = to_si(text, unit)
    except NetsimError as exc:
        raise exc.located(option) from None
    if not (math.isfinite(value) and value > 0):
        raise NetsimError(f"must be > 0 {unit}, got '{text}'", option)
    return value


def load_analysis(args: argparse.Namespace):
    """Read, filter and analyse the pulse the options describe (options checked first)."""
    from netsim.pulse import analyse, butterworth, cfc_filter, read_pulse

    v0 = None if args.v0 is None else _positive_option(args.v0, "m/s", "--v0")
    if getattr(args, "mass", None) is not None:
        _positive_option(args.mass, "kg", "--mass")
    pulse = read_pulse(
        args.data,
        time_col=args.time_col,
        accel_col=args.accel_col,
        accel_unit=args.accel_unit,
        time_unit=args.time_unit,
        curve=args.curve,
        channel=args.channel,
    )
    a = pulse.a
    try:
        if args.cfc is not None:
            a = cfc_filter(a, pulse.dt, args.cfc, args.standard)
        elif args.butter is not None:
            a = butterworth(a, pulse.dt, *_butter_numbers(args.butter))
    except NetsimError as exc:
        option = f"--cfc {args.cfc}" if args.cfc is not None else f"--butter {args.butter}"
        raise exc.located(f"{pulse.source} {option}") from None
    if v0 is not None:
        source = "given"
    elif pulse.v0:
        v0, source = pulse.v0, "file header"
    else:
        source = ""
    return pulse, analyse(pulse.t, a, v0, v0_source=source)


def cmd_pulse(args: argparse.Namespace) -> int:
    _check_output(args.out, args.force, (".csv",), "--out")
    _check_output(args.plot, args.force, FIGURE_SUFFIXES, "--plot")
    pulse, res = load_analysis(args)
    figures = res.figures()
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        print(f"{pulse.source} {pulse.channel}: {len(pulse.t)} samples at {1 / pulse.dt:g} Hz")
        rows = [
            ("impact speed v0", res.v0, "m/s", f"({res.v0_source})"),
            (
                "maximum crush",
                res.max_crush,
                "m",
                "" if math.isfinite(res.rebound_velocity) else "(largest in the record)",
            ),
            ("time of maximum crush", res.t_max_crush * 1e3, "ms", ""),
            ("rebound velocity", res.rebound_velocity, "m/s", ""),
            ("time of separation", res.t_separation * 1e3, "ms", ""),
            ("coefficient of restitution", res.restitution, "-", ""),
            ("delta-V", res.delta_v, "m/s", ""),
            ("OLC", res.olc / G, "g", f"({res.olc:.1f} m/s2)"),
            ("THIV (longitudinal)", res.thiv, "m/s", ""),
            ("ASI (longitudinal)", res.asi, "-", ""),
        ]
        for name, value, unit, note in rows:
            if math.isfinite(value):
                print(f"  {name:<28}{value:>10.4f} {unit:<4}{note}")
            else:  # the record does not reach it; a warning says why
                print(f"  {name:<28}{'-':>10} {unit:<4}(not reached)")
    if args.out:
        import csv as _csv

        def write(path: str) -> None:
            with open(path, "w", newline="") as fh:
                w = _csv.writer(fh)
                w.writerow(PULSE_CSV_HEADER)
                w.writerows(zip(res.t.tolist(), res.a.tolist(), res.v.tolist(), res.x.tolist()))

        _write_atomic(args.out, write)
        print(f"wrote {args.out}", file=sys.stderr if args.json else sys.stdout)
    if args.plot:
        from netsim.plot import plot_pulse

        _write_atomic(args.plot, lambda p: plot_pulse(pulse, res, p))
        print(f"wrote {args.plot}", file=sys.stderr if args.json else sys.stdout)
    return 0


# -- crush-curve -----------------------------------------------------------------------------------
CRUSH_CURVE_HELP = """\
The measured force-crush curve of a test, as a table a crush-spring reads.

F = -m a [N] (compression positive; a [m/s2] with +x toward the barrier, so the car
decelerates) against the crush x [m] of the pulse analysis (the double integral of a from v0,
zero at first contact, time zero).  Loading branch: from contact to the maximum crush, with the
crush strictly increasing.  Unloading branch: from the maximum crush to separation, where the
force first falls to zero after it, in time order.  energy_absorbed = integral of F dx over
loading [J]; energy_returned = -integral of F dx over unloading [J];
restitution = sqrt(energy_returned / energy_absorbed); f_max: the force at maximum crush [N];
k_unload = f_max^2 / (2 energy_returned) [N/m], the linear unloading from the top of the loading
curve that returns the measured energy; permanent_crush = max_crush - f_max / k_unload [m].
The CSV has the columns crush [m], force [N] and branch (loading or unloading).  A negative
measured force on the loading branch (the structure ringing) is written as 0 N, since a
crush-spring cannot pull: energy_clipped [J] is the area that adds to the loading table, and a
warning gives the scale = energy_absorbed / (energy_absorbed + energy_clipped) with which a
crush-spring reading it absorbs the measured energy."""


def cmd_crush_curve(args: argparse.Namespace) -> int:
    from netsim.pulse.crush_curve import CSV_HEADER, from_analysis

    _check_output(args.out, args.force, (".csv",), "--out")
    _check_output(args.plot, args.force, FIGURE_SUFFIXES, "--plot")
    for option, path in (("--out", args.out), ("--plot", args.plot)):
        _check_not_input(path, args.data, option)
    mass = _positive_option(args.mass, "kg", "--mass")
    pulse, res = load_analysis(args)
    curve = from_analysis(res, mass)
    if args.json:
        figures = {
            **curve.figures(),
            "mass": mass,
            "v0": res.v0,
            "v0_source": res.v0_source,
            "warnings": curve.warnings,
        }
        print(json.dumps(figures, indent=2))
    else:
        header_mass = ""
        if pulse.mass and not math.isclose(pulse.mass, mass, rel_tol=1e-6):
            header_mass = f"(the file header's: {pulse.mass:g} kg)"
        print(f"{pulse.source} {pulse.channel}: force-crush curve, F = -m a")
        rows = [
            ("test mass m", mass, "kg", ".6g", header_mass),
            ("impact speed v0", res.v0, "m/s", ".4f", f"({res.v0_source})"),
            ("maximum crush", curve.max_crush, "m", ".4f", ""),
            ("time of maximum crush", curve.t_max_crush * 1e3, "ms", ".2f", ""),
            ("force at maximum crush", curve.f_max / 1e3, "kN", ".2f", "(f_max)"),
            ("energy absorbed", curve.energy_absorbed / 1e3, "kJ", ".3f", "(loading)"),
            ("energy clipped", curve.energy_clipped / 1e3, "kJ", ".3f", "(negative F as 0)"),
            ("energy returned", curve.energy_returned / 1e3, "kJ", ".3f", "(unloading)"),
            ("restitution", curve.restitution, "-", ".4f", ""),
            ("unloading stiffness", curve.k_unload / 1e3, "kN/m", ".1f", "(k_unload)"),
            ("permanent crush", curve.permanent_crush, "m", ".4f", "(linear unloading)"),
            ("time of separation", curve.t_separation * 1e3, "ms", ".2f", ""),
        ]
        for name, value, unit, fmt, note in rows:
            if math.isfinite(value):
                print(f"  {name:<26}{format(value, fmt):>12} {unit:<5}{note}")
            else:  # the record does not reach it; a warning says why
                print(f"  {name:<26}{'-':>12} {unit:<5}(not reached)")
    import csv as _csv

    def write(path: str) -> None:
        with open(path, "w", newline="") as fh:
            w = _csv.writer(fh)
            w.writerow(CSV_HEADER)
            w.writerows(curve.rows())

    _write_atomic(args.out, write)
    told = sys.stderr if args.json else sys.stdout
    print(
        f"wrote {args.out} ({len(curve.loading.t)} loading and {len(curve.unloading.t)} "
        "unloading rows)",
        file=told,
    )
    if args.plot:
        from netsim.plot import plot_crush_curve

        title = f"{Path(pulse.source).name} {pulse.channel}".strip()
        _write_atomic(args.plot, lambda p: plot_crush_curve(curve, p, title=title))
        print(f"wrote {args.plot}", file=told)
    return 0


def _check_not_input(path: str | None, data: str, option: str) -> None:
    """Refuse, even with --force, an output that would replace the data it is computed from."""
    try:
        same = bool(path) and os.path.samefile(path, data)
    except OSError:  # one of them does not exist (yet): they cannot be the same file
        same = False
    if same:
        raise NetsimError(f"{option} '{path}' is the data file itself: choose another name")


# -- fit -----------------------------------------------------------------------------------------
def _fit_progress(label: str):
    """A tqdm counter of a fit's evaluations, iterations and best cost on a terminal; nothing
    when stderr is piped."""
    if not sys.stderr.isatty():
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(desc=f"fitting {label}", unit=" runs", leave=False, file=sys.stderr)
    shown = [-1]

    def update(evaluations: int, iterations: int, cost: float) -> None:
        bar.update(evaluations - bar.n)
        # every iteration is drawn (each costs a Jacobian's worth of runs); runs in between
        # are drawn at tqdm's own pace
        bar.set_postfix_str(f"iteration {iterations}, cost {cost:.4g}", refresh=False)
        if iterations != shown[0]:
            shown[0] = iterations
            bar.refresh()

    return update, bar.close


def _fit_options(args: argparse.Namespace) -> dict:
    """Keyword arguments of netsim.fit.fit from --max-nfev, --rtol, --atol."""
    return {"max_nfev": args.max_nfev, "rtol": args.rtol, "atol": args.atol}


def _data_source(args: argparse.Namespace, pulse) -> dict:
    """What a fitted file records about its data: file, channel, filter."""
    if args.cfc is not None:
        filt = f"CFC {args.cfc} ({args.standard})"
    elif args.butter:
        filt = f"Butterworth {args.butter} (order, Hz), zero phase"
    else:
        filt = "none"
    return {"data": str(args.data), "channel": str(pulse.channel), "filter": filt}


def _run_fit(model, data, params, args, pulse, mass, target: str = "x", node=None):
    """Fit ``model`` to one pulse (``pulse`` its file), or to several channels when ``data``
    is a list of netsim.fit.Channel (``pulse`` and ``node`` then None)."""
    from netsim.fit import fit

    update, close = _fit_progress(model.spec.name)
    try:
        return fit(
            model,
            data,
            params,
            target,
            node,
            mass=mass,
            source=None if pulse is None else _data_source(args, pulse),
            progress=update,
            **_fit_options(args),
        )
    finally:
        close()


FIT_HELP = """Fit a model's parameters to a crash pulse: the crush (or acceleration) of a node of
the model matches the test's, with V0 held at the test's and the masses scaled to its mass.

Several channels at once: repeat --data, each followed by its own options, e.g.
  netsim fit two-mass.yaml --cfc 60 --data v10146.EV5 --curve 93 --node aft \\
                                    --data v10146.EV5 --curve 95 --node fore --weight 2
--curve, --channel, --time-col, --accel-col, --time-unit, --accel-unit, --node and --weight
given after a --data apply to that file; given before the first --data, to every file that
does not give its own.  Each --data needs its own --node.  --cfc, --butter, --standard, --v0
and --mass apply to every file.  The residual stacks the channels' (each scaled by its own
peak, as a single channel's is) times the root of their weights; one window covers them all
(the latest channel's separation), and their V0 must agree."""


def _weight(text: str) -> float:
    """``--weight W``: a positive finite number."""
    try:
        w = float(text)
    except ValueError:
        w = math.nan
    if not (math.isfinite(w) and w > 0):
        raise argparse.ArgumentTypeError(f"'{text}': give a positive number, e.g. 1 or 0.5")
    return w


def _data_files(args: argparse.Namespace) -> list[argparse.Namespace]:
    """One namespace per --data of fit, each with its own PER_FILE options: those following
    it, else those given before the first --data (defaults for every file).  With several
    files each needs exactly one --node of its own."""
    defaults: dict = {}
    files: list[dict] = []
    nodes: list[int] = []  # --node options after each --data
    for dest, value in args.in_order:
        if dest == "data":
            files.append({"data": value})
            nodes.append(0)
            continue
        (files[-1] if files else defaults)[dest] = value
        if dest == "node" and files:
            nodes[-1] += 1
    base = {**vars(args), **{k: None for k in PER_FILE}, "weight": 1.0}
    out = [argparse.Namespace(**{**base, **defaults, **f}) for f in files]
    if len(files) > 1:
        example = "e.g. --data A --node aft --data B --node fore"
        if "node" in defaults:
            raise NetsimError(
                "it comes before the first --data: with several --data files give one --node "
                f"after each ({example})",
                f"--node {defaults['node']}",
            )
        if sum(nodes) != len(files):
            raise NetsimError(
                f"{len(files)} --data files but {sum(nodes)} --node option"
                f"{'' if sum(nodes) == 1 else 's'}: give one --node after each --data (the "
                f"model's node whose motion that file measured; {example})",
                "--node",
            )
        for ns, count in zip(out, nodes):
            if count != 1:
                raise NetsimError(
                    f"{count} --node options follow it: give exactly one after each --data",
                    _data_label(ns),
                )
    return out


def _data_label(args: argparse.Namespace) -> str:
    """How messages name one --data file: the file and the options that pick its channel."""
    label = f"--data {args.data}"
    if args.curve is not None:
        label += f" --curve {args.curve}"
    if args.channel is not None:
        label += f" --channel {args.channel}"
    return label


def _common_mass(files: list[argparse.Namespace], pulses: list) -> float | None:
    """The test mass [kg] of fit's data files: --mass, else their headers' (which must agree,
    as their V0 must), else None (also with --model-mass)."""
    from netsim.fit import V0_TOLERANCE

    if files[0].mass is not None or files[0].model_mass:
        return _test_mass(files[0], pulses[0])
    known = [(ns, p.mass) for ns, p in zip(files, pulses) if p.mass]
    for ns, m in known[1:]:
        first, m0 = known[0]
        if abs(m - m0) > V0_TOLERANCE * max(m, m0):
            raise NetsimError(
                f"its header's test mass {m:.6g} kg differs from {m0:.6g} kg of "
                f"{_data_label(first)}: the channels of one test share one mass (check the "
                "files are of one test, or give --mass)",
                _data_label(ns),
            )
    return known[0][1] if known else None


def cmd_fit(args: argparse.Namespace) -> int:
    from netsim import spec
    from netsim.fit import Channel, FitError

    out = args.out or f"{Path(args.model).stem}-fitted.yaml"
    _check_output(out, args.force)
    files = _data_files(args)
    for ns in files:
        _check_not_input(out, ns.data, "--out")
    model = spec.load(args.model)
    if len(files) > 1:
        from netsim.fit import check_node

        for ns in files:  # a misnamed node is refused before any file is read
            check_node(model, ns.node)
    loaded = [load_analysis(ns) for ns in files]
    pulses = [p for p, _ in loaded]
    params = [p.strip() for p in args.params.split(",")] if args.params else None
    mass = _common_mass(files, pulses)
    if len(files) == 1:
        (pulse, data), ns = loaded[0], files[0]
        todo, node = data, ns.node
    else:
        pulse, data, node = None, None, None
        todo = [
            Channel(d, ns.node, ns.weight, _data_source(ns, p), _data_label(ns))
            for ns, (p, d) in zip(files, loaded)
        ]
    try:
        result = _run_fit(model, todo, params, args, pulse, mass, args.target, node)
    except FitError as exc:  # the fit ran but means nothing: a failure, not a usage error
        print(f"netsim: error: {exc}", file=sys.stderr)
        return 1
    v0 = loaded[0][1].v0  # the model is held at the first channel's
    _write_atomic(out, lambda p: Path(p).write_text(result.model.to_yaml(out)))
    if args.json:
        print(json.dumps({**result.as_dict(), "v0": v0, "out": out}, indent=2))
        for w in result.warnings:
            print(f"netsim: warning: {w}", file=sys.stderr)
        return 0
    held = f"V0 {v0:.4g} m/s held" + (f", mass {mass:.6g} kg" if mass else "")
    window = f"window 0-{result.window[1] * 1e3:.1f} ms"
    if len(files) == 1:
        print(
            f"{model.spec.name} fitted to {files[0].data} (target {args.target}, node "
            f"{result.node}, {held}, {window})"
        )
    else:
        print(
            f"{model.spec.name} fitted to {len(files)} channels at once (target "
            f"{args.target}, {held}, {window})"
        )
        for ns, ch in zip(files, result.channels):
            print(
                f"  {_data_label(ns)} at node {ch.node} (weight {ch.weight:g}): rms crush "
                f"error {ch.rms_crush * 1e3:.2f} mm, rms acceleration error "
                f"{ch.rms_accel / G:.2f} g"
            )
    for name, value in result.values.items():
        err = result.stderr[name]
        flag = "" if result.identifiable[name] else "  (not identifiable)"
        flag += "  (at bound)" if result.at_bound[name] else ""
        print(
            f"  {name:<28}{value:>14.6g} +- {err:<10.3g} (start {result.initial[name]:.6g})" + flag
        )
    print(
        f"  rms crush error {result.rms_crush * 1e3:.2f} mm, rms acceleration error "
        f"{result.rms_accel / G:.2f} g; {result.evaluations} runs, "
        f"{result.iterations} iterations ({result.method})"
    )
    for w in result.warnings:
        print(f"warning: {w}")
    print(f"wrote {out}")
    return 0


def _test_mass(args: argparse.Namespace, pulse) -> float | None:

    if args.mass is not None:
        return _positive_option(args.mass, "kg", "--mass")
    return None if args.model_mass else pulse.mass


# -- compare -----------------------------------------------------------------------------------
WINDOW_RECORD, WINDOW_CONTACT = "record", "contact"
WINDOW_HELP = (
    "the rated interval, from contact (t = 0) to: 'record' (default: the end of the record, "
    "so the rebound after separation counts), 'contact' (the test's separation, else twice "
    "its time of maximum crush: the fits' window) or a time such as '300 ms'"
)


def _window_option(text: str) -> str | float:
    """``--window``: ``"record"``, ``"contact"`` or a positive time [s]."""
    word = text.strip().lower()
    if word in (WINDOW_RECORD, WINDOW_CONTACT):
        return word
    try:
        return _positive_option(text, "s", f"--window {text}")
    except NetsimError as exc:
        raise NetsimError(
            f"{exc.message} (give 'record', 'contact' or a time such as '300 ms')",
            f"--window {text}",
        ) from None


def cmd_compare(args: argparse.Namespace) -> int:
    import numpy as np

    from netsim import spec
    from netsim.assemble import assemble
    from netsim.compare import compare_one
    from netsim.fit import FitError, auto_method, current_value
    from netsim.reduce import reduce
    from netsim.solve import simulate

    _check_output(args.plot, args.force)
    models = [spec.load(path) for path in args.models]
    nodes = _compared_nodes(models, args.node)  # a misnamed --node before any work
    until = _window_option(args.window)
    pulse, data = load_analysis(args)
    t_contact = data.t_separation if np.isfinite(data.t_separation) else 2 * data.t_max_crush
    t_record = float(data.t[-1])
    if until == WINDOW_RECORD:
        t_end = t_record
    elif until == WINDOW_CONTACT:
        t_end = min(t_contact, t_record)
    elif until > t_record + float(np.median(np.diff(data.t))):
        raise NetsimError(
            f"{until * 1e3:g} ms is past the end of the record ({t_record * 1e3:g} ms): give a "
            "shorter time, or 'record'",
            f"--window {args.window}",
        )
    else:  # up to a sample beyond: '300 ms' for a record whose last sample is at 299.9 ms
        t_end = min(until, t_record)
    mass = _test_mass(args, pulse)
    rows, curves, failed, warned, kept = [], [], [], [], []
    for model, node in zip(models, nodes):
        if args.no_fit:
            net, fitted = model.network(), {}
        elif args.keep_fitted and model.spec.fitted:
            # the values the file holds now of the parameters its fit record names
            names = [p for p in (model.spec.fitted.get("params") or {}) if isinstance(p, str)]
            net, fitted = model.network(), {p: current_value(model, p) for p in names}
            kept.append(model.spec.name)
        else:
            try:
                fr = _run_fit(model, data, None, args, pulse, mass, node=node)
            except FitError as exc:  # one model's fit failing leaves the others' ranking
                failed.append({"model": model.spec.name, "error": str(exc)})
                continue
            net, fitted = fr.model.network(), fr.values
            warned += [f"{model.spec.name}: {w}" for w in fr.warnings]
        settings = model.run_settings()
        ode = reduce(assemble(net))
        method = settings["method"]
        if method == "auto":
            method = auto_method(ode, float(data.t[-1]), settings.get("rtol", 1e-9))
        res = simulate(
            ode,
            float(data.t[-1]),
            t_eval=data.t[data.t >= 0],
            max_crush_of=[node],
            method=method,
            rtol=settings["rtol"],
            atol=settings["atol"],
        )
        rows.append(compare_one(model.spec.name, res, node, data, t_end, fitted))
        rows[-1].as_fitted = model.spec.name in kept
        curves.append((model.spec.name, res, node))
    order = sorted(range(len(rows)), key=lambda i: -rows[i].score)
    if args.json:
        print(
            json.dumps(
                {
                    "data": str(args.data),
                    "v0": data.v0,
                    "window": [0.0, t_end],
                    "contact": [0.0, t_contact],
                    "ranking": [rows[i].as_dict() for i in order],
                    "failed": failed,
                    "warnings": warned,
                },
                indent=2,
            )
        )
    else:
        picked = "" if args.curve is None and args.channel is None else f" {pulse.channel}"
        print(
            f"{args.data}{picked}: C = {data.max_crush:.4f} m at {data.t_max_crush * 1e3:.1f} "
            f"ms, rebound {data.rebound_velocity:.3f} m/s; contact 0-{t_contact * 1e3:.1f} ms"
            + ("" if args.no_fit else ", each model fitted to the crush over it")
            + (f" (as netsim fit wrote them: {', '.join(kept)})" if kept else "")
            + (
                f"; node {args.node} of each model (of a single-mass model, its mass)"
                if args.node
                else ""
            )
            + f"; rated 0-{t_end * 1e3:.1f} ms"
        )
        head = (
            f"{'rank':<5}{'model':<22}{'score':>7}{'ISO x':>7}{'ISO a':>7}{'dC [mm]':>9}"
            f"{'dt_m [ms]':>10}{'rms x [mm]':>11}{'dv_r [m/s]':>11}{'dt_sep [ms]':>12}"
        )
        print(head)
        for rank, i in enumerate(order, 1):
            r = rows[i]
            print(
                f"{rank:<5}{r.model:<22}{r.score:>7.3f}{r.rating_crush.overall:>7.3f}"
                f"{r.rating_accel.overall:>7.3f}{r.crush_error * 1e3:>9.1f}"
                f"{r.t_max_crush_error * 1e3:>10.1f}{r.rms_crush * 1e3:>11.1f}"
                f"{r.rebound_error:>11.3f}{r.t_separation_error * 1e3:>12.1f}"
            )
        for f in failed:
            print(f"-    {f['model']:<22}fit failed: {f['error']}")
        for w in warned:
            print(f"warning: {w}")
    if args.json:
        for w in warned:
            print(f"netsim: warning: {w}", file=sys.stderr)
    for f in failed:
        print(f"netsim: error: {f['model']}: {f['error']}", file=sys.stderr)
    if args.plot and curves:
        from netsim.plot import plot_comparison

        _write_atomic(args.plot, lambda p: plot_comparison(data, curves, t_end, p, t_contact))
        print(f"wrote {args.plot}", file=sys.stderr if args.json else sys.stdout)
    return 1 if failed else 0


def _compared_nodes(models: list, node: str | None) -> list[str]:
    """The node compared of each model: a single-mass model's mass, else ``node`` (--node;
    refused if a model with several masses lacks it, or if no model has it), else the
    heaviest mass."""
    from netsim.fit import check_node

    out = []
    for model in models:
        net = model.network()
        masses = [n for n, nd in net.nodes.items() if nd.mass > 0]
        if not masses:
            raise NetsimError("the model has no mass to compare with the test", model.source)
        if len(masses) == 1:
            out.append(masses[0])
        elif node:
            out.append(check_node(model, node))
        else:
            out.append(max(masses, key=lambda n: net.nodes[n].mass))
    if node and node not in out:  # every model has one mass, none of them this one
        check_node(models[0], node)
    return out


def add_fit_options(p: argparse.ArgumentParser) -> None:
    from netsim.fit import FIT_ATOL, FIT_RTOL

    p.add_argument(
        "--max-nfev",
        type=int,
        help="stop the fit after this many residual evaluations (default 100 per parameter; "
        "each iteration adds one run per parameter for the Jacobian)",
    )
    p.add_argument(
        "--rtol",
        type=float,
        help=f"relative tolerance of the fit's simulations (default {FIT_RTOL:g})",
    )
    p.add_argument(
        "--atol",
        type=float,
        help=f"absolute tolerance of the fit's simulations, m and m/s (default {FIT_ATOL:g})",
    )


# -- sweep ---------------------------------------------------------------------------------------
SWEEP_HELP = """Run many variants of a model and write one CSV row of key figures per variant.

--vary NAME=START:STOP:N varies a parameter (as the model's parameters section spells it) or a
key path (elements.spring.k, nodes.car.mass, nodes.car.v0) over N evenly spaced values from
START to STOP, in SI or with units (k=100 kN/m:300 kN/m:5); several --vary give the full grid.
With --sample N the variants are N random draws (--vary NAME=START:STOP): --dist uniform on
[START, STOP] (the default) or normal with mean (START+STOP)/2 and sd (STOP-START)/4, from
--seed S (default 0).

Columns: each varied name (SI), then for each mass NODE: NODE.max_crush [m] (the largest),
NODE.t_max_crush [s], NODE.rebound_velocity [m/s], NODE.t_separation [s], NODE.peak_decel
[m/s^2] (-min a over the output samples); energy_balance_error; error (the message of a variant
that failed, else empty). A quantity a run does not have (no separation) is an empty cell.
"""


def _check_not_model(out: str, model: str) -> None:
    """Refuse, even with --force, an --out that is the model file or a file it reads."""
    from netsim import spec
    from netsim.sweeps import input_files

    try:
        files = input_files(spec.load(model))
    except NetsimError:  # the model's own error is reported when it is loaded
        files = [model]
    for f in files:
        try:
            same = os.path.samefile(out, f)
        except OSError:  # one of them does not exist (yet): they cannot be the same file
            same = False
        if same:
            what = "the model file itself" if f == files[0] else f"a file the model reads ({f})"
            raise NetsimError(f"--out '{out}' is {what}: choose another name")


def cmd_sweep(args: argparse.Namespace) -> int:
    from netsim import spec
    from netsim.sweeps import sweep

    _check_not_model(args.out, args.model)
    _check_output(args.out, args.force, (".csv",), "--out")
    model = spec.load(args.model)
    result = sweep(
        model,
        args.vary,
        sample=args.sample,
        dist=args.dist,
        seed=args.seed,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=sys.stderr.isatty(),
    )
    _write_atomic(args.out, result.to_csv)
    failed = sum(1 for e in result.column("error") if e)
    note = f", {failed} failed (see column error)" if failed else ""
    print(f"wrote {args.out} ({len(result)} variants{note})")
    return 0


# -- entry point ----------------------------------------------------------------------------------
class ArgumentParser(argparse.ArgumentParser):
    """argparse with its usage errors on one line, like every other netsim error."""

    def error(self, message: str) -> NoReturn:
        text = " ".join(message.split())
        self.exit(EXIT_USAGE, f"netsim: error: {text} (see '{self.prog} --help')\n")


class _VersionAction(argparse.Action):
    """``--version``: the version read (from the package metadata) only when asked for."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, **kwargs):
        kwargs.setdefault("help", "show program's version number and exit")
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        from netsim import __version__

        print(f"netsim {__version__}")  # on stdout, as argparse's own version action
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="netsim", description=__doc__)
    p.add_argument("--version", action=_VersionAction)
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("simulate", help="run a model file")
    s.add_argument("model")
    s.add_argument("--t-end", help="end time, e.g. 0.3 or '300 ms'")
    s.add_argument("--method", help="auto, exact, LSODA, BDF, Radau, RK45, DOP853")
    s.add_argument("--rtol", type=float)
    s.add_argument("--atol", type=float)
    s.add_argument("--out", help="results file, .csv or .json")
    s.add_argument("--plot", help="figure file, .png")
    s.add_argument("--set", nargs="+", metavar="NAME=VALUE", help="override parameters or keys")
    s.add_argument(
        "--max-rows",
        type=int,
        metavar="N",
        help="allow an output of up to N rows (default: up to 10 million values in all)",
    )
    s.add_argument("--force", action="store_true", help="overwrite existing output files")
    s.set_defaults(func=cmd_simulate)

    li = sub.add_parser(
        "linearize",
        help="state-space A, B, C, D of a model, its modes and characteristic polynomial",
    )
    li.add_argument("model")
    li.add_argument("--set", nargs="+", metavar="NAME=VALUE", help="override parameters or keys")
    li.add_argument("--json", action="store_true", help="one JSON object (SI)")
    li.set_defaults(func=cmd_linearize)

    c = sub.add_parser("check", help="reproduce the reference paper's numbers")
    c.add_argument("--json", action="store_true")
    c.add_argument("--method", help="solver for the simulations (default: each file's, auto)")
    c.set_defaults(func=cmd_check)

    e = sub.add_parser("elements", help="list element types with parameters and units")
    e.set_defaults(func=cmd_elements)

    v = sub.add_parser("validate", help="check a model file without running it")
    v.add_argument("model")
    v.add_argument("--max-rows", type=int, metavar="N", help="as for simulate")
    v.set_defaults(func=cmd_validate)

    sc = sub.add_parser("schema", help="print the model file JSON Schema")
    sc.set_defaults(func=cmd_schema)

    pu = sub.add_parser("pulse", help="filter, integrate and summarise a crash pulse")
    pu.add_argument("data", help="CSV, NHTSA .EV5 (or a curve file beside it), ISO-MME")
    add_data_options(pu)
    pu.add_argument("--out", help="processed CSV: t [s], a [m/s2], v [m/s], x [m]")
    pu.add_argument("--plot", help="figure of a, v and crush")
    pu.add_argument("--json", action="store_true", help="key figures as JSON (SI)")
    pu.add_argument("--force", action="store_true")
    pu.set_defaults(func=cmd_pulse)

    cc = sub.add_parser(
        "crush-curve",
        help="measured force-crush curve (loading, unloading) for a crush-spring",
        description=CRUSH_CURVE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    cc.add_argument("data", help="CSV, NHTSA .EV5 (or a curve file beside it), ISO-MME")
    add_data_options(cc)
    cc.add_argument("--mass", required=True, help="test mass, e.g. 1719 or '1.719 t' (F = -m a)")
    cc.add_argument(
        "--out",
        required=True,
        help="CSV for a crush-spring: crush [m], force [N], branch (loading or unloading)",
    )
    cc.add_argument("--plot", help="figure of the force-crush loop and the linear unloading")
    cc.add_argument("--json", action="store_true", help="figures as JSON (SI)")
    cc.add_argument("--force", action="store_true", help="overwrite existing output files")
    cc.set_defaults(func=cmd_crush_curve)

    fi = sub.add_parser(
        "fit",
        help="fit a model's parameters to a crash pulse, or to several channels at once",
        description=FIT_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    fi.add_argument("model")
    fi.add_argument(
        "--data",
        required=True,
        action=_InOrder,
        help="pulse file (as for pulse); repeat it to fit several channels at once",
    )
    add_data_options(fi, per_file=True)
    fi.add_argument(
        "--params",
        help="comma-separated parameter names or key paths (default: the model's named parameters)",
    )
    fi.add_argument(
        "--target",
        default="x",
        choices=["x", "a", "both"],
        help="match the crush (x), the acceleration (a) or both",
    )
    fi.add_argument(
        "--node",
        action=_InOrder,
        help="the model's node that carries the accelerometer (default: the heaviest mass; "
        "with several --data, one after each)",
    )
    fi.add_argument(
        "--weight",
        type=_weight,
        default=1.0,
        action=_InOrder,
        help="weight of this --data file's residual in a fit to several (default 1)",
    )
    fi.add_argument("--out", help="fitted model file (default: MODEL-fitted.yaml here)")
    fi.add_argument("--mass", help="test mass (default: the file header's; models are rescaled)")
    fi.add_argument("--model-mass", action="store_true", help="keep the model's own masses")
    add_fit_options(fi)
    fi.add_argument("--json", action="store_true")
    fi.add_argument("--force", action="store_true")
    fi.set_defaults(func=cmd_fit)

    co = sub.add_parser("compare", help="rank models against a test (ISO/TS 18571 and more)")
    co.add_argument("data")
    co.add_argument("models", nargs="+", metavar="MODEL.yaml")
    add_data_options(co)
    co.add_argument("--no-fit", action="store_true", help="compare the models as they are")
    co.add_argument(
        "--keep-fitted",
        action="store_true",
        help="compare a model file that netsim fit wrote (it has a 'fitted' record) as it is, "
        "fit the others",
    )
    co.add_argument(
        "--node",
        help="the node compared in a model with several masses (e.g. the compartment or the "
        "fore-frame); a single-mass model is compared at its mass (default: the heaviest mass)",
    )
    co.add_argument("--mass", help="test mass (default: the file header's; models are rescaled)")
    co.add_argument("--model-mass", action="store_true", help="keep the models' own masses")
    add_fit_options(co)
    co.add_argument("--window", default=WINDOW_RECORD, metavar="UNTIL", help=WINDOW_HELP)
    co.add_argument("--plot", help="overlay figure of crush and acceleration (paper's Fig. 18)")
    co.add_argument("--json", action="store_true")
    co.add_argument("--force", action="store_true")
    co.set_defaults(func=cmd_compare)

    sw = sub.add_parser(
        "sweep",
        help="run many variants of a model (a grid or random draws), one CSV row each",
        description=SWEEP_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sw.add_argument("model")
    sw.add_argument(
        "--vary",
        action="append",
        required=True,
        metavar="NAME=START:STOP:N",
        help="a parameter or key path and its range; repeat it for a grid",
    )
    sw.add_argument("--sample", metavar="N", help="N random draws instead of the grid")
    sw.add_argument("--dist", choices=["uniform", "normal"], help="of the draws (default uniform)")
    sw.add_argument("--seed", type=int, metavar="S", help="of the draws (default 0)")
    sw.add_argument(
        "--workers", metavar="N", help="local processes (default: the cores; 1: in this process)"
    )
    sw.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on a Dask distributed cluster (pip install 'netsim[dask]')",
    )
    sw.add_argument("--out", required=True, help="the sweep's CSV")
    sw.add_argument("--force", action="store_true", help="overwrite an existing --out")
    sw.set_defaults(func=cmd_sweep)

    pl = sub.add_parser("plot", help="plot columns of a results CSV")
    pl.add_argument("results")
    pl.add_argument("--y", required=True, help="comma-separated columns, e.g. car.x,car.v")
    pl.add_argument("--out", help="figure file (default: RESULTS.png)")
    pl.add_argument("--force", action="store_true")
    pl.set_defaults(func=cmd_plot)
    return p


def _say(text: str) -> None:
    """One line on stderr; a stderr that is gone (a cut ``2>&1 | head``) is not an error.

    Control characters (from a hostile file's column names, say) are shown escaped, so a
    message can neither span lines nor drive the terminal.
    """
    line = " ".join(text.splitlines())
    line = "".join(c if c.isprintable() else repr(c)[1:-1] for c in line)
    try:
        print(line, file=sys.stderr)
    except (BrokenPipeError, ValueError):
        pass


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    # one line, without the source location and code line Python shows by default
    prefix = "" if issubclass(category, NetsimWarning) else f"{category.__name__}: "
    _say(f"netsim: warning: {prefix}{message}")


def _on_sigterm(signum: int, frame) -> None:
    # SIGTERM stops a run as Ctrl-C does, so the same cleanup runs (no temporary file left)
    raise KeyboardInterrupt


def _silence_stdout() -> None:
    """After a cut pipe: point stdout at /dev/null so the interpreter's last flush is quiet."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # not a real file (in-process capture)
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status.

    0 success; 1 a result that departs (``check``); 2 bad input or an output that cannot be
    written, one line on stderr; 130 interrupted (Ctrl-C or SIGTERM); 141 stdout was closed
    early (``netsim elements | head -1``), quietly, as Unix tools stopped by SIGPIPE.
    """
    main_thread = threading.current_thread() is threading.main_thread()
    old_term = signal.signal(signal.SIGTERM, _on_sigterm) if main_thread else None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", NetsimWarning)
            warnings.showwarning = _show_warning
            return _run(argv)
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, old_term)


def _run(argv: list[str] | None) -> int:
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as exc:  # --help, --version or a usage error, already printed
            return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
        code = args.func(args)
        sys.stdout.flush()  # a cut pipe shows here, not as a traceback at interpreter exit
        return code
    except NetsimError as exc:
        _say(f"netsim: error: {exc}")
        return getattr(exc, "exit_status", EXIT_USAGE)
    except KeyboardInterrupt:
        _say("netsim: interrupted")
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except OSError as exc:  # the environment, not netsim: say it in one line
        where = f"{exc.filename}: " if exc.filename else ""
        _say(f"netsim: error: {where}{exc.strerror or exc}")
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
