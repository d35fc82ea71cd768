"""``netsim check``: the paper's numbers against netsim's closed forms and simulations.

Each row is one quantity of one model: the paper's printed value, the closed form evaluated
from the paper's own inputs, and (for crush and time) the simulation of the model file from
``models/`` assembled as a network.  ``paper_agrees`` is False where the printed value differs
from the closed form by more than half a unit of its last printed digit; ``note`` says why.
The simulated value must match the closed form within ``SIM_TOL`` (relative).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from importlib import resources

import numpy as np

from netsim import closed_forms as cf
from netsim.solve import simulate
from netsim.spec import Model, load

SIM_TOL = 1e-6
M = 873.0  # kg, the Fiesta with its instruments and dummy
V_RAW = 10.8  # m/s, from the raw (unfiltered) pulse, section 3
V = 9.86  # m/s, the paper's impact velocity (it writes "= 35 km/h"; 35 km/h is 9.72 m/s)


@dataclass
class Row:
    quantity: str
    model: str
    unit: str
    paper: float | None
    closed_form: float | None
    simulated: float | None
    decimals: int = 0
    note: str = ""

    @property
    def paper_agrees(self) -> bool | None:
        if self.paper is None or self.closed_form is None or not np.isfinite(self.closed_form):
            return None
        return bool(abs(self.paper - self.closed_form) <= 0.5 * 10**-self.decimals * (1 + 1e-9))

    @property
    def sim_error(self) -> float | None:
        if self.simulated is None or self.closed_form is None:
            return None
        return abs(self.simulated - self.closed_form) / max(abs(self.closed_form), 1e-300)

    def as_dict(self) -> dict:
        d = asdict(self)
        d.pop("decimals")
        d["paper_agrees"] = self.paper_agrees
        return d


def model_file(name: str) -> Model:
    """A model of the bundled library (``models/NAME.yaml``)."""
    with resources.as_file(resources.files("netsim.models") / f"{name}.yaml") as path:
        return load(path)


def _run(name: str, method: str | None):
    model = model_file(name)
    settings = model.run_settings()
    if method:
        settings["method"] = method
    net = model.network()
    return net, simulate(net, **settings)


def _k(net) -> float:
    return net.elements["spring"].params["k"]


def _c(net) -> float:
    return net.elements["damper"].params["c"]


def rows(method: str | None = None) -> list[Row]:
    """The reproduction table; ``method`` overrides the model files' solver (default auto)."""
    out: list[Row] = [
        Row(
            "V0",
            "all filtered-data models (sec. 2)",
            "m/s",
            V,
            35 / 3.6,
            None,
            2,
            "the paper writes 9.86 m/s = 35 km/h; 35 km/h is 9.72 m/s and 9.86 m/s is 35.5 km/h; "
            "netsim uses the 9.86 m/s the paper computes with",
        ),
    ]
    # Section 3, Table 1: Kelvin model from the raw pulse, f = 2.9375 Hz, zeta = 0.1.
    net, res = _run("kelvin-raw", method)
    k, c = _k(net), _c(net)
    mname = "Kelvin, raw data (sec. 3)"
    C, t_m = cf.kelvin_max_crush(k, c, M, V_RAW)
    Cs, ts = res.max_crush("car")
    out += [
        Row("k", mname, "N/m", 297392, cf.kelvin_stiffness(2.9375, M), None),
        Row("c", mname, "N*s/m", 3223, cf.kelvin_damping(2.9375, 0.1, M), None),
        Row("max crush", mname, "m", 0.50, C, Cs, 2),
        Row("t max crush", mname, "s", 0.080, t_m, ts, 3),
    ]
    # Section 5.1, Table 2: Kelvin model from the filtered pulse.
    net, res = _run("kelvin-filtered", method)
    k, c = _k(net), _c(net)
    mname = "Kelvin, filtered (sec. 5.1)"
    C, t_m = cf.kelvin_max_crush(k, c, M, V)
    Cs, ts = res.max_crush("car")
    out += [
        Row("zeta", mname, "-", None, cf.kelvin_zeta(k, c, M), None, 2),
        Row(
            "max crush",
            mname,
            "m",
            0.43,
            C,
            Cs,
            2,
            "paper's k, c and V0 = 9.86 m/s give 44.7 cm, not the printed 43 cm",
        ),
        Row("t max crush", mname, "s", 0.076, t_m, ts, 3),
    ]
    # Section 5.2, Table 3: spring-mass model, k from C = 0.52 m and V = 9.86 m/s (Eq. 7).
    net, res = _run("spring-mass", method)
    k = _k(net)
    mname = "spring-mass (sec. 5.2)"
    C, t_m = cf.spring_mass_max_crush(k, M, V)
    Cs, ts = res.max_crush("car")
    out += [
        Row("k", mname, "N/m", 313878, cf.spring_mass_stiffness(0.52, V, M), None),
        Row("max crush", mname, "m", 0.52, C, Cs, 2),
        Row("t max crush", mname, "s", 0.083, t_m, ts, 3),
        Row("c* (Eq. 16)", mname, "N*s/m", 8277, cf.transition_damping(k, M), None),
    ]
    # Section 7.1: Maxwell model with transition damping.
    net, res = _run("maxwell-transition", method)
    k, c = _k(net), _c(net)
    mname = "Maxwell, c = c* (sec. 7.1)"
    k_cf, cstar_cf = cf.maxwell_transition_from_omega(37.52, M)
    out += [
        Row(
            "omega",
            mname,
            "rad/s",
            37.52,
            cf.maxwell_transition_omega(0.52, V),
            None,
            2,
            "Eq. (18) tends to 2V/omega, so C = 0.52 m gives 37.92 rad/s; the paper's k uses "
            "37.52 (and prints it as 37.24^2)",
        ),
        Row("k", mname, "N/m", 1228966, k_cf, None),
        Row("c*", mname, "N*s/m", 16377, cstar_cf, None),
        Row(
            "final crush (Eq. 17)",
            mname,
            "m",
            0.52,
            cf.maxwell_final_crush(V, M, c),
            float(res["car.x"][-1]),
            2,
            "with omega = 37.52 rad/s the asymptote is 52.6 cm; 52 cm needs 37.92 rad/s",
        ),
    ]
    # Section 7.2: complete Maxwell model from the fitted roots a = -14.79, b = 21.06.
    net, res = _run("maxwell", method)
    k, c = _k(net), _c(net)
    mname = "Maxwell (sec. 7.2)"
    k_cf, c_cf = cf.maxwell_from_roots(-14.79, 21.06, M)
    C, t_m = cf.maxwell_max_crush(k, c, M, V)
    Cs, ts = res.max_crush("car")
    out += [
        Row("c", mname, "N*s/m", 19546, c_cf, None),
        Row(
            "k",
            mname,
            "N/m",
            578171,
            k_cf,
            None,
            0,
            "the paper multiplies -2a by the rounded c = 19546; the exact c gives 578160",
        ),
        Row("max crush", mname, "m", 0.52, C, Cs, 2),
        Row("t max crush", mname, "s", 0.104, t_m, ts, 3),
        Row("final crush (Eq. 17)", mname, "m", None, cf.maxwell_final_crush(V, M, c), None, 2),
    ]
    # Section 6, Fig. 14: same k, c, m, v0; the Maxwell model peaks later than the Kelvin one.
    for name, label, form in (
        ("fig14-kelvin", "Kelvin (Fig. 14)", cf.kelvin_max_crush),
        ("fig14-maxwell", "Maxwell (Fig. 14)", cf.maxwell_max_crush),
    ):
        net, res = _run(name, method)
        k, c = _k(net), _c(net)
        C, t_m = form(k, c, 5.0, 10.0)
        Cs, ts = res.max_crush("car")
        out += [
            Row("max crush", label, "m", None, C, Cs, 3),
            Row("t max crush", label, "s", None, t_m, ts, 3),
        ]
    return out


def failures(table: list[Row]) -> list[Row]:
    """Rows whose simulation departs from the closed form by more than SIM_TOL."""
    return [r for r in table if r.sim_error is not None and not r.sim_error <= SIM_TOL]


def format_table(table: list[Row]) -> str:
    def num(x: float | None, dec: int) -> str:
        if x is None:
            return "-"
        if not np.isfinite(x):
            return "inf"
        return f"{x:,.{max(dec + 3, 0)}f}" if abs(x) < 100 else f"{x:,.1f}"

    head = (
        "model",
        "quantity",
        "unit",
        "paper",
        "closed form",
        "simulated",
        "sim. rel. err",
        "paper vs formula",
    )
    lines = [head]
    noted = [r for r in table if r.note]
    for r in table:
        mark = f" [{noted.index(r) + 1}]" if r.note else ""
        agree = {None: "", True: "ok", False: "DIFFERS"}[r.paper_agrees] + mark
        err = "-" if r.sim_error is None else f"{r.sim_error:.1e}"
        paper = "-" if r.paper is None else f"{r.paper:,.{r.decimals}f}"
        lines.append(
            (
                r.model,
                r.quantity,
                r.unit,
                paper,
                num(r.closed_form, r.decimals),
                num(r.simulated, r.decimals),
                err,
                agree,
            )
        )
    widths = [max(len(str(row[i])) for row in lines) for i in range(len(head))]
    text = ["  ".join(str(c).ljust(w) for c, w in zip(row, widths)).rstrip() for row in lines]
    text.insert(1, "  ".join("-" * w for w in widths))
    notes = [f"  [{i}] {r.model}, {r.quantity}: {r.note}" for i, r in enumerate(noted, 1)]
    return "\n".join(text + (["", "Notes:"] + notes if notes else []))
