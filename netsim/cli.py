"""The ``netsim`` command line.  Every user error is one line on stderr and exit status 2."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from netsim.errors import NetsimError

EXIT_USAGE = 2


def _check_output(path: str | None, force: bool) -> None:
    if path and Path(path).exists() and not force:
        raise NetsimError(f"'{path}' exists; pass --force to overwrite it, or choose another name")


def _write_atomic(path: str, write: Callable[[str], None]) -> None:
    """Write through a temporary file so a failed run never leaves a half-written output."""
    target = Path(path)
    if not target.parent.exists():
        raise NetsimError(f"cannot write '{path}': folder '{target.parent}' does not exist")
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=target.suffix)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would make the output private
    try:
        write(tmp)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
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

    for out in (args.out, args.plot):
        _check_output(out, args.force)
    if args.out and Path(args.out).suffix.lower() not in (".csv", ".json"):
        raise NetsimError(f"--out '{args.out}': write .csv or .json")
    model = spec.load(args.model)
    if args.set:
        model = model.with_overrides(args.set)
    settings = model.run_settings()
    for key, value in (("method", args.method), ("rtol", args.rtol), ("atol", args.atol)):
        if value is not None:
            settings[key] = value
    if args.t_end is not None:
        settings["t_end"] = model.quantity(args.t_end, "s", "--t-end")
    net = model.network()
    update, close = _progress(settings["t_end"])
    try:
        res = simulate(net, progress=update, **settings)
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
        _write_atomic(args.plot, lambda p: plot_columns(data, cols, p, title=model.spec.name))
        print(f"wrote {args.plot}")
    return 0


def summary(name: str, net, res) -> str:
    """The table ``netsim simulate`` prints: crush, its time and rebound for every mass."""
    lines = [
        f"{name}: {len(net.nodes)} nodes, {len(net.elements)} elements, "
        f"method {res.info.get('method')}, t_end {res.t[-1]:g} s",
        f"{'mass':<12}{'max crush [m]':>15}{'at [ms]':>10}{'rebound v [m/s]':>17}{'at [ms]':>10}",
    ]
    for m in res.masses:
        C, t_m = res.max_crush(m)
        v_r, t_r = res.rebound(m)
        rb = "-" if math.isnan(v_r) else f"{v_r:.4f}"
        tr = "-" if math.isnan(t_r) else f"{t_r * 1e3:.2f}"
        found = f"max_crush:{m}" in res.events and len(res.events[f"max_crush:{m}"])
        lines.append(
            f"{m:<12}{C:>15.6f}{t_m * 1e3:>10.2f}{rb:>17}{tr:>10}"
            + ("" if found else "   (no rebound: largest sampled crush)")
        )
    lines.append(f"energy balance error: {res.energy_balance_error:.2e} (relative)")
    return "\n".join(lines)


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
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from netsim import spec
    from netsim.assemble import assemble
    from netsim.reduce import reduce

    model = spec.load(args.model)
    model.run_settings()
    ode = reduce(assemble(model.network()))
    r, names = ode.roles, ode.dae.node_names
    roles = ", ".join(
        f"{label}: {', '.join(names[i] for i in idx)}"
        for label, idx in (
            ("inertial", r.inertial),
            ("first-order", r.first_order),
            ("algebraic", r.algebraic),
            ("fixed", r.fixed),
        )
        if len(idx)
    )
    print(f"{args.model}: ok ({len(names)} nodes, {len(ode.y0) - 2} states; {roles})")
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    from netsim.spec import json_schema

    print(json.dumps(json_schema(), indent=2))
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from netsim.plot import plot_columns, read_csv

    out = args.out or str(Path(args.results).with_suffix(".png"))
    _check_output(out, args.force)
    data = read_csv(args.results)
    cols = [c.strip() for c in args.y.split(",") if c.strip()]
    _write_atomic(out, lambda p: plot_columns(data, cols, p, source=args.results))
    print(f"wrote {out}")
    return 0


# -- pulse -----------------------------------------------------------------------------------------
def add_data_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--time-col", help="CSV: name of the time column (default: first)")
    p.add_argument("--accel-col", help="CSV: name of the acceleration column (default: second)")
    p.add_argument("--accel-unit", default="g", help="CSV: g (default) or m/s2")
    p.add_argument(
        "--time-unit",
        choices=["s", "ms"],
        help="CSV: time unit (default: s, or ms when the column name says so)",
    )
    p.add_argument("--curve", type=int, help="EV5: curve number")
    p.add_argument("--channel", help="ISO-MME: channel number or code")
    p.add_argument(
        "--v0",
        help="impact speed, e.g. 9.86 or '35 km/h' (default: from the file, "
        "else estimated from the pulse)",
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument("--cfc", type=int, help="SAE J211 channel class: 60, 180, 600, 1000")
    g.add_argument("--butter", help="zero-phase Butterworth ORDER,HZ, e.g. 3,300 (the paper's)")
    p.add_argument(
        "--standard",
        default="J211",
        choices=["J211", "ISO6487"],
        help="CFC design-frequency factor (default J211)",
    )


def load_analysis(args: argparse.Namespace):
    """Read, filter and analyse the pulse the options describe."""
    from netsim.pulse import analyse, butterworth, cfc_filter, read_pulse
    from netsim.units import to_si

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
    if args.cfc is not None:
        a = cfc_filter(a, pulse.dt, args.cfc, args.standard)
    elif args.butter:
        try:
            order, hz = args.butter.split(",")
            a = butterworth(a, pulse.dt, int(order), float(hz))
        except ValueError:
            raise NetsimError(f"--butter '{args.butter}': write ORDER,HZ, e.g. 3,300") from None
    if args.v0 is not None:
        try:
            v0, source = to_si(args.v0, "m/s"), "given"
        except NetsimError as exc:
            raise exc.located("--v0") from None
    elif pulse.v0:
        v0, source = pulse.v0, "file header"
    else:
        v0, source = None, ""
    return pulse, analyse(pulse.t, a, v0, v0_source=source)


def cmd_pulse(args: argparse.Namespace) -> int:
    for out in (args.out, args.plot):
        _check_output(out, args.force)
    pulse, res = load_analysis(args)
    figures = res.figures()
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        print(f"{pulse.source} {pulse.channel}: {len(pulse.t)} samples at {1 / pulse.dt:g} Hz")
        rows = [
            ("impact speed v0", res.v0, "m/s", f"({res.v0_source})"),
            ("maximum crush", res.max_crush, "m", ""),
            ("time of maximum crush", res.t_max_crush * 1e3, "ms", ""),
            ("rebound velocity", res.rebound_velocity, "m/s", ""),
            ("time of separation", res.t_separation * 1e3, "ms", ""),
            ("coefficient of restitution", res.restitution, "-", ""),
            ("delta-V", res.delta_v, "m/s", ""),
            ("OLC", res.olc / 9.80665, "g", f"({res.olc:.1f} m/s2)"),
            ("THIV (longitudinal)", res.thiv, "m/s", ""),
            ("ASI (longitudinal)", res.asi, "-", ""),
        ]
        for name, value, unit, note in rows:
            print(f"  {name:<28}{value:>10.4f} {unit:<4}{note}")
    if args.out:
        import csv as _csv

        def write(path: str) -> None:
            with open(path, "w", newline="") as fh:
                w = _csv.writer(fh)
                w.writerow(["t", "a", "v", "x"])
                w.writerows(zip(res.t.tolist(), res.a.tolist(), res.v.tolist(), res.x.tolist()))

        _write_atomic(args.out, write)
        print(f"wrote {args.out}", file=sys.stderr if args.json else sys.stdout)
    if args.plot:
        from netsim.plot import plot_pulse

        _write_atomic(args.plot, lambda p: plot_pulse(pulse, res, p))
        print(f"wrote {args.plot}", file=sys.stderr if args.json else sys.stdout)
    return 0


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
            source=_data_source(args, pulse),
            progress=update,
            **_fit_options(args),
        )
    finally:
        close()


def cmd_fit(args: argparse.Namespace) -> int:
    from netsim import spec
    from netsim.fit import FitError

    out = args.out or f"{Path(args.model).stem}-fitted.yaml"
    _check_output(out, args.force)
    model = spec.load(args.model)
    pulse, data = load_analysis(args)
    params = [p.strip() for p in args.params.split(",")] if args.params else None
    mass = _test_mass(args, pulse)
    try:
        result = _run_fit(model, data, params, args, pulse, mass, args.target, args.node)
    except FitError as exc:  # the fit ran but means nothing: a failure, not a usage error
        print(f"netsim: error: {exc}", file=sys.stderr)
        return 1
    _write_atomic(out, lambda p: Path(p).write_text(result.model.to_yaml()))
    if args.json:
        print(json.dumps({**result.as_dict(), "v0": data.v0, "out": out}, indent=2))
        for w in result.warnings:
            print(f"netsim: warning: {w}", file=sys.stderr)
    else:
        held = f"V0 {data.v0:.4g} m/s held" + (f", mass {mass:.6g} kg" if mass else "")
        print(
            f"{model.spec.name} fitted to {args.data} (target {args.target}, node "
            f"{result.node}, {held}, window 0-{result.window[1] * 1e3:.1f} ms)"
        )
        for name, value in result.values.items():
            err = result.stderr[name]
            flag = "" if result.identifiable[name] else "  (not identifiable)"
            flag += "  (at bound)" if result.at_bound[name] else ""
            print(
                f"  {name:<28}{value:>14.6g} +- {err:<10.3g} (start {result.initial[name]:.6g})"
                + flag
            )
        print(
            f"  rms crush error {result.rms_crush * 1e3:.2f} mm, rms acceleration error "
            f"{result.rms_accel / 9.80665:.2f} g; {result.evaluations} runs, "
            f"{result.iterations} iterations ({result.method})"
        )
        for w in result.warnings:
            print(f"warning: {w}")
        print(f"wrote {out}")
    return 0


def _test_mass(args: argparse.Namespace, pulse) -> float | None:
    from netsim.units import to_si

    if args.mass is not None:
        return to_si(args.mass, "kg")
    return None if args.model_mass else pulse.mass


# -- compare -----------------------------------------------------------------------------------
def cmd_compare(args: argparse.Namespace) -> int:
    import numpy as np

    from netsim import spec
    from netsim.assemble import assemble
    from netsim.compare import compare_one
    from netsim.fit import FitError, auto_method
    from netsim.reduce import reduce
    from netsim.solve import simulate

    _check_output(args.plot, args.force)
    pulse, data = load_analysis(args)
    t_end = data.t_separation if np.isfinite(data.t_separation) else 2 * data.t_max_crush
    mass = _test_mass(args, pulse)
    rows, curves, failed, warned = [], [], [], []
    for path in args.models:
        model = spec.load(path)
        if args.no_fit:
            net = model.network()
            node = max(
                (n for n in net.nodes if net.nodes[n].mass > 0), key=lambda n: net.nodes[n].mass
            )
            fitted = {}
        else:
            try:
                fr = _run_fit(model, data, None, args, pulse, mass)
            except FitError as exc:  # one model's fit failing leaves the others' ranking
                failed.append({"model": model.spec.name, "error": str(exc)})
                continue
            net, node, fitted = fr.model.network(), fr.node, fr.values
            warned += [f"{model.spec.name}: {w}" for w in fr.warnings]
        settings = model.run_settings()
        ode = reduce(assemble(net))
        method = auto_method(ode) if settings["method"] == "auto" else settings["method"]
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
        curves.append((model.spec.name, res, node))
    order = sorted(range(len(rows)), key=lambda i: -rows[i].score)
    if args.json:
        print(
            json.dumps(
                {
                    "data": str(args.data),
                    "v0": data.v0,
                    "window": [0.0, t_end],
                    "ranking": [rows[i].as_dict() for i in order],
                    "failed": failed,
                    "warnings": warned,
                },
                indent=2,
            )
        )
    else:
        print(
            f"{args.data}: C = {data.max_crush:.4f} m at {data.t_max_crush * 1e3:.1f} ms, "
            f"rebound {data.rebound_velocity:.3f} m/s; contact 0-{t_end * 1e3:.1f} ms"
            + ("" if args.no_fit else ", each model fitted to the crush")
        )
        head = (
            f"{'rank':<5}{'model':<22}{'score':>7}{'ISO x':>7}{'ISO a':>7}{'dC [mm]':>9}"
            f"{'dt_m [ms]':>10}{'rms x [mm]':>11}{'dv_r [m/s]':>11}"
        )
        print(head)
        for rank, i in enumerate(order, 1):
            r = rows[i]
            print(
                f"{rank:<5}{r.model:<22}{r.score:>7.3f}{r.rating_crush.overall:>7.3f}"
                f"{r.rating_accel.overall:>7.3f}{r.crush_error * 1e3:>9.1f}"
                f"{r.t_max_crush_error * 1e3:>10.1f}{r.rms_crush * 1e3:>11.1f}"
                f"{r.rebound_error:>11.3f}"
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

        _write_atomic(args.plot, lambda p: plot_comparison(data, curves, t_end, p))
        print(f"wrote {args.plot}", file=sys.stderr if args.json else sys.stdout)
    return 1 if failed else 0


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


# -- entry point ----------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="netsim", description=__doc__)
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
    s.add_argument("--force", action="store_true", help="overwrite existing output files")
    s.set_defaults(func=cmd_simulate)

    c = sub.add_parser("check", help="reproduce the reference paper's numbers")
    c.add_argument("--json", action="store_true")
    c.add_argument("--method", help="solver for the simulations (default: each file's, auto)")
    c.set_defaults(func=cmd_check)

    e = sub.add_parser("elements", help="list element types with parameters and units")
    e.set_defaults(func=cmd_elements)

    v = sub.add_parser("validate", help="check a model file without running it")
    v.add_argument("model")
    v.set_defaults(func=cmd_validate)

    sc = sub.add_parser("schema", help="print the model file JSON Schema")
    sc.set_defaults(func=cmd_schema)

    pu = sub.add_parser("pulse", help="filter, integrate and summarise a crash pulse")
    pu.add_argument("data", help="CSV, NHTSA .EV5 (or a curve file beside it), ISO-MME")
    add_data_options(pu)
    pu.add_argument("--out", help="processed CSV: t, a, v, x (SI)")
    pu.add_argument("--plot", help="figure of a, v and crush")
    pu.add_argument("--json", action="store_true", help="key figures as JSON (SI)")
    pu.add_argument("--force", action="store_true")
    pu.set_defaults(func=cmd_pulse)

    fi = sub.add_parser("fit", help="fit a model's parameters to a crash pulse")
    fi.add_argument("model")
    fi.add_argument("--data", required=True, dest="data", help="pulse file (as for pulse)")
    add_data_options(fi)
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
    fi.add_argument("--node", help="the model's node that carries the accelerometer")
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
    co.add_argument("--mass", help="test mass (default: the file header's; models are rescaled)")
    co.add_argument("--model-mass", action="store_true", help="keep the models' own masses")
    add_fit_options(co)
    co.add_argument("--plot", help="overlay figure of crush and acceleration (paper's Fig. 18)")
    co.add_argument("--json", action="store_true")
    co.add_argument("--force", action="store_true")
    co.set_defaults(func=cmd_compare)

    pl = sub.add_parser("plot", help="plot columns of a results CSV")
    pl.add_argument("results")
    pl.add_argument("--y", required=True, help="comma-separated columns, e.g. car.x,car.v")
    pl.add_argument("--out", help="figure file (default: RESULTS.png)")
    pl.add_argument("--force", action="store_true")
    pl.set_defaults(func=cmd_plot)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except NetsimError as exc:
        print(f"netsim: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("netsim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
