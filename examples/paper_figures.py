"""Regenerate the reference paper's response figures (5, 9, 11, 13, 14, 15, 17, 18) as PNGs.

Every curve comes from a model file of ``models/`` assembled and solved by netsim; no equation
of motion is written here.  Usage: ``python examples/paper_figures.py [OUT_DIR]``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from netsim import simulate
from netsim.paper_check import model_file
from netsim.plot import overlay, plot_columns

SINGLE = {  # figure -> (model file, title)
    5: ("kelvin-raw", "Fig. 5: Kelvin model, raw data (k = 297392 N/m, c = 3223 N s/m)"),
    9: ("kelvin-filtered", "Fig. 9: Kelvin model, filtered data (k = 344150 N/m, c = 2427 N s/m)"),
    11: ("spring-mass", "Fig. 11: spring-mass model (k = 313878 N/m)"),
    15: ("maxwell-transition", "Fig. 15: Maxwell model at the transition damping c*"),
    17: ("maxwell", "Fig. 17: complete Maxwell model (k = 578171 N/m, c = 19546 N s/m)"),
}


def run(name: str, *overrides: str):
    model = model_file(name)
    if overrides:
        model = model.with_overrides(list(overrides))
    return simulate(model.network(), **model.run_settings())


def main(out_dir: str = "figures") -> list[Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for fig, (name, title) in SINGLE.items():
        res = run(name)
        path = out / f"fig{fig:02d}-{name}.png"
        plot_columns({"t": res.t, **res.data}, ["car.x", "car.v", "car.a"], path, title)
        written.append(path)

    # Fig. 13: the Maxwell model built on the spring-mass stiffness, for damping from c* up.
    k = model_file("spring-mass").network().elements["spring"].params["k"]
    c_star = (k * 873.0) ** 0.5 / 2
    curves = []
    for factor in (1, 1.5, 2, 4, 10):
        res = run(
            "maxwell",
            f"elements.spring.k={k}",
            f"elements.damper.c={factor * c_star}",
            "simulate.t_end=0.4",
        )
        curves.append((f"Maxwell, c = {factor:g} c*", res.t, res["car.x"]))
    sm = run("spring-mass", "simulate.t_end=0.4")
    curves.append(("spring-mass (c = inf)", sm.t, sm["car.x"]))
    written.append(out / "fig13-maxwell-damping.png")
    overlay(curves, written[-1], "crush [m]", "Fig. 13: Maxwell responses for several dampings")

    # Fig. 14: Kelvin and Maxwell with the same k, c, m, v0.
    curves = [
        (label, r.t, r["car.x"])
        for label, r in (("Kelvin", run("fig14-kelvin")), ("Maxwell", run("fig14-maxwell")))
    ]
    written.append(out / "fig14-kelvin-vs-maxwell.png")
    overlay(
        curves,
        written[-1],
        "displacement [m]",
        "Fig. 14: k = 100 N/m, c = 15 N s/m, m = 5 kg, v0 = 10 m/s",
    )

    # Fig. 18: the four pole-impact models together.
    curves = []
    for label, name in (
        ("spring-mass", "spring-mass"),
        ("Kelvin", "kelvin-filtered"),
        ("Maxwell, c = c*", "maxwell-transition"),
        ("Maxwell", "maxwell"),
    ):
        res = run(name, "simulate.t_end=0.3")
        curves.append((label, res.t, res["car.x"]))
    written.append(out / "fig18-models.png")
    overlay(curves, written[-1], "crush [m]", "Fig. 18: the models of the pole impact")
    return written


if __name__ == "__main__":
    for p in main(*sys.argv[1:]):
        print(f"wrote {p}")
