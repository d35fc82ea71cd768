"""Write the text files of the hostile crash-data corpus (tests/hostile/data/).

Run from the repository root: ``python tests/hostile/make_data.py``.  One small file (or
folder) per class of malformed or awkward input; tests/test_hostile_data.py runs every command
that reads crash data on each of them.  Binary files (UTF-16, random bytes, NULs, a huge sparse
file, a FIFO) are made by the test itself, in a temporary folder.
"""

from __future__ import annotations

import math
from pathlib import Path

OUT = Path(__file__).resolve().parent / "data"
G = 9.80665
DT = 5e-4


def half_sine(dv: float, width: float = 0.1, t0: float = -0.004, t1: float = 0.14):
    """(t [s], a [m/s2]) of a half-sine deceleration with velocity change ``dv`` [m/s]."""
    peak = dv * math.pi / (2 * width)
    n = int(round((t1 - t0) / DT)) + 1
    out = []
    for i in range(n):
        t = t0 + i * DT
        a = -peak * math.sin(math.pi * t / width) if 0 <= t <= width else 0.0
        out.append((t, a))
    return out


def csv_text(rows, head="t [s],a [g]", sep=",", unit=G, comments=()):
    """CSV text of (t, a) rows, a in units of ``unit`` [m/s2], after comments and a header."""
    lines = [*comments, head] if head else list(comments)
    lines += [f"{t:.6f}{sep}{a / unit:.6f}" for t, a in rows]
    return "\n".join(lines) + "\n"


def main() -> None:
    OUT.mkdir(exist_ok=True)
    good = half_sine(12.0)  # v0 10 m/s: stops at ~55 ms and rebounds at 2 m/s
    v0 = ("# v0: 10 m/s",)

    def write(name: str, text: str, encoding: str = "utf-8") -> None:
        (OUT / name).write_text(text, encoding=encoding, newline="")

    # -- pulse CSVs -------------------------------------------------------------------------
    write(
        "latin1.csv",
        csv_text(good, "Zeit [s],Beschleunigung (g)", comments=("# Prüfstand: Stoß é", *v0)),
        encoding="latin-1",
    )
    write("no-header.csv", csv_text(good, head=None, comments=v0))
    write(
        "semicolon-decimal-comma.csv",
        "# v0: 10 m/s\nt [s];a [g]\n"
        + "".join(f"{t:.6f};{a / G:.6f}\n".replace(".", ",") for t, a in good),
    )
    write("tab.csv", csv_text(good, "t [s]\ta [g]", sep="\t", comments=v0))
    write("spaces.csv", csv_text(good, None, sep="   ", comments=v0))
    write("one-column.csv", "t|a\n" + "".join(f"{t:.6f}|{a:.6f}\n" for t, a in good))
    write("adams-time-name.csv", csv_text(good, "Time (s) - Adams export,a_g", comments=v0))
    write("ms2-read-as-g.csv", csv_text(good, "t,a", unit=1.0, comments=v0))
    write("never-stops.csv", csv_text(half_sine(5.0), comments=v0))
    write("mass-zero.csv", csv_text(good, comments=(*v0, "# mass: 0 kg")))
    write("v0-zero.csv", csv_text(good, comments=("# v0: 0 km/h",)))
    write("no-t0-sample.csv", csv_text([(t + DT / 2, a) for t, a in good], comments=v0))
    write(
        "absurd-rate.csv",
        "t [s],a [g]\n"
        + "".join(f"{i * 1e-12:.6e},{-20 * math.sin(i / 50):.6f}\n" for i in range(200)),
    )
    write("empty.csv", "")
    write("comments-only.csv", "# v0: 10 m/s\n# nothing else\n")
    write("header-only.csv", "t,a\n")
    write("ragged.csv", "t,a\n0,1\n0.0002\n0.0004,1,2\n")
    write("text-values.csv", "t,a\n" + "".join(f"{i * DT},minus one\n" for i in range(30)))
    write(
        "nan-inf.csv",
        "t,a\n" + "".join(f"{i * DT},{'inf' if i == 5 else 'nan'}\n" for i in range(30)),
    )
    write("long-line.csv", "t,a\n" + "9" * 200_000 + ",1\n")
    write("huge-numbers.csv", "t,a\n" + "".join(f"{i * DT},1e308\n" for i in range(30)))

    # -- NHTSA EV5 ------------------------------------------------------------------------------
    curve = "".join(f"{t:.6f}\t{a / G:.6f}\n" for t, a in good)
    for folder, instrumentation in (
        ("ev5-no-instrumentation", ""),
        ("ev5-empty-instrumentation", "----- INSTRUMENTATION -----\n"),
    ):
        d = OUT / folder
        d.mkdir(exist_ok=True)
        (d / "t1.EV5").write_text("----- EV5 -----\n----- TEST -----\nV5|TEST\n" + instrumentation)
        (d / "t1.001").write_text(curve)
    d = OUT / "ev5-latin1"
    d.mkdir(exist_ok=True)
    inst = "|".join(
        [
            "1",
            "1",
            "AC",
            "01",
            "VECG",
            "XG",
            "SEC",
            "G'S",
            "10000",
            "Gerät é",
            "",
            "",
            "",
            "36.0",
            "",
            "",
            "",
            "",
            "",
            "VÉHICULE X",
        ]
    )
    (d / "t1.EV5").write_text(
        "----- EV5 -----\n----- INSTRUMENTATION -----\n" + inst + "\n", encoding="latin-1"
    )
    (d / "t1.001").write_text(curve)
    d = OUT / "ev5-bad-curve"
    d.mkdir(exist_ok=True)
    (d / "t1.001").write_text("0.0 1.0\n0.1 x\n")
    (d / "t1.EV5").write_text("----- EV5 -----\n")

    # -- ISO-MME --------------------------------------------------------------------------------
    def channel_file(dt: str = "0.0005") -> str:
        head = (
            "Channel code                :10VEHC0000ACXP\n"
            f"Sampling interval           :{dt}\n"
            "Unit                        :g\n"
            "Time of first sample        :-0.004\n"
        )
        return head + "".join(f"{a / G:.6f}\n" for _, a in good)

    for folder, chn, dt in (
        ("mme-good", "Name of channel 001         :10VEHC0000ACXP\n", "0.0005"),
        ("mme-channel-not-a-number", "Name of channel 0x1         :10VEHC0000ACXP\n", "0.0005"),
        ("mme-zero-interval", "Name of channel 001         :10VEHC0000ACXP\n", "0"),
    ):
        d = OUT / folder / "Channel"
        d.mkdir(parents=True, exist_ok=True)
        (d / "t.chn").write_text("Number of channels          :1\n" + chn)
        (d / "t.001").write_text(channel_file(dt))

    # -- results CSVs (netsim plot) -----------------------------------------------------------
    write("results-latin1.csv", "t,car.x,Kraft é.f\n0,0,0\n0.1,0.2,5\n", encoding="latin-1")
    write("results-ragged.csv", "t,car.x\n0,0\n0.1\n")
    write("results-text.csv", "t,car.x\n0,zero\n")
    write("results-header-only.csv", "t,car.x\n")
    write("results-no-t.csv", "time,car.x\n0,0\n1,1\n")
    write("results-repeated-names.csv", "t,car.x,car.x\n0,0,0\n1,1,1\n")


if __name__ == "__main__":
    main()
