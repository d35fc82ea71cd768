"""The hostile crash-data corpus: every command that reads crash data or results, on every file.

tests/hostile/data/ holds one small text file (or folder) per class of malformed or awkward
input (written by tests/hostile/make_data.py); the binary classes (UTF-16, random bytes, NULs,
a file over the size limit, a FIFO, folders where files belong) are made here in a temporary
folder.  Each command runs in-process through ``netsim.cli.main`` and must

* exit 0, 1 or 2, with no traceback; an error is one line ``netsim: error: ...``;
* finish within TIME_LIMIT seconds, with a traced memory peak below MEMORY_LIMIT;
* for the classes whose handling is specified, say the expected thing (or read the file right).
"""

from __future__ import annotations

import contextlib
import io
import os
import random
import resource
import signal
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from netsim.cli import main
from netsim.pulse import read_pulse

ROOT = Path(__file__).resolve().parent
DATA = ROOT / "hostile" / "data"
MODEL = str(ROOT.parent / "models" / "spring-mass.yaml")
TIME_LIMIT = 5.0  # s per command
MEMORY_LIMIT = 200e6  # bytes traced per command
RSS_LIMIT = 1e9  # bytes resident, for the untraced runs


class CaseTimeout(BaseException):
    """A case ran past TIME_LIMIT (a BaseException: no handler in netsim swallows it)."""


def _timeout(signum, frame):
    raise CaseTimeout(f"more than {TIME_LIMIT} s")


def run(argv: list[str], traced: bool = True) -> tuple[int, str, str]:
    """``main(argv)`` with its output captured, its time and memory bounded.

    ``traced``: bound the memory by tracemalloc's peak.  A fit or a comparison that runs its
    simulations is 5-10 times slower traced, so those are bounded by the process's peak
    resident size instead (a looser bound, but a blow-up still shows).
    """
    out, err = io.StringIO(), io.StringIO()
    if traced:
        tracemalloc.start()
    # a hang is stopped, not waited for: the alarm raises what main() does not catch
    previous = signal.signal(signal.SIGALRM, _timeout)
    signal.setitimer(signal.ITIMER_REAL, TIME_LIMIT)
    start = time.perf_counter()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        elapsed = time.perf_counter() - start
        if traced:
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
    text = out.getvalue() + err.getvalue()
    assert code in (0, 1, 2), (argv, code, text)
    assert "Traceback" not in text, text
    assert elapsed < TIME_LIMIT, (argv, f"{elapsed:.1f} s")
    if traced:
        assert peak < MEMORY_LIMIT, (argv, f"{peak / 1e6:.0f} MB traced")
    else:
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: kB
        assert rss < RSS_LIMIT, (argv, f"{rss / 1e6:.0f} MB resident")
    if code == 2:
        lines = err.getvalue().splitlines()
        errors = [ln for ln in lines if ln.startswith("netsim: error: ")]
        assert len(errors) == 1 and lines[-1] == errors[0], err.getvalue()
    return code, out.getvalue(), err.getvalue()


def commands(path: Path, *options: str, tmp: Path) -> dict[str, list[str]]:
    """Every command that reads a crash pulse, on ``path``."""
    return {
        "pulse": ["pulse", str(path), *options, "--json"],
        "crush-curve": [
            "crush-curve",
            str(path),
            *options,
            "--mass",
            "1000",
            "--json",
            "--out",
            str(tmp / "curve.csv"),
        ],
        "fit": ["fit", MODEL, "--data", str(path), *options, "--out", str(tmp / "fit.yaml")],
        "compare": ["compare", str(path), MODEL, *options, "--no-fit"],
    }


# -- the binary classes, made at test time ---------------------------------------------------
@pytest.fixture(scope="module")
def made(tmp_path_factory) -> Path:
    from netsim.plot import _figure

    _figure()  # matplotlib's first import is not a case's time
    d = tmp_path_factory.mktemp("hostile")
    good = (DATA / "tab.csv").read_text()
    (d / "utf16-bom.csv").write_text(good, encoding="utf-16")
    (d / "utf16-no-bom.csv").write_bytes(good.encode("utf-16-le"))
    rng = random.Random(8)
    (d / "random.csv").write_bytes(bytes(rng.randrange(256) for _ in range(4096)))
    (d / "nul.csv").write_bytes(b"t,a\n" + b"0,1\x00\n" * 50)
    with open(d / "huge.csv", "wb") as fh:  # sparse: no disk, no time
        fh.truncate(60 * 2**20)
    os.mkfifo(d / "fifo.csv")
    (d / "folder.csv").mkdir()
    ev5 = d / "ev5-header-folder"
    ev5.mkdir()
    (ev5 / "h.EV5").mkdir()
    (ev5 / "h.001").write_text((DATA / "ev5-latin1" / "t1.001").read_text())
    ev5b = d / "ev5-binary-curve"
    ev5b.mkdir()
    (ev5b / "h.EV5").write_text("----- EV5 -----\n")
    (ev5b / "h.001").write_bytes(bytes(rng.randrange(256) for _ in range(2048)))
    mme = d / "mme-channel-folder" / "Channel"
    mme.mkdir(parents=True)
    (mme / "t.chn").write_text("Name of channel 001         :X\n")
    (mme / "t.001").mkdir()
    mme2 = d / "mme-binary-list" / "Channel"
    mme2.mkdir(parents=True)
    (mme2 / "t.chn").write_bytes(b"\xff\xfe\x00\x00" * 100)
    (d / "results-utf16.csv").write_text("t,car.x\n0,0\n1,1\n", encoding="utf-16")
    (d / "results-binary.csv").write_bytes(bytes(rng.randrange(256) for _ in range(4096)))
    return d


# (file, extra options, the message of its refusal or None where it is read)
PULSES = [
    ("latin1.csv", [], None),
    ("no-header.csv", [], None),
    ("semicolon-decimal-comma.csv", [], None),
    ("tab.csv", [], None),
    ("spaces.csv", [], None),
    ("adams-time-name.csv", [], None),
    ("ms2-read-as-g.csv", [], None),
    ("never-stops.csv", [], None),
    ("no-t0-sample.csv", [], None),
    ("absurd-rate.csv", [], None),
    ("absurd-rate.csv", ["--cfc", "60"], "more than 100000 times"),
    ("absurd-rate.csv", ["--butter", "3,300"], "more than 100000 times"),
    ("one-column.csv", [], "found 1 column(s) separated by commas"),
    ("empty.csv", [], "empty file"),
    ("comments-only.csv", [], "empty file"),
    ("header-only.csv", [], "only 0 samples"),
    ("ragged.csv", [], "ragged.csv:3: 1 value(s)"),
    ("text-values.csv", [], "text-values.csv:2: 'minus one'"),
    ("nan-inf.csv", [], "non-finite"),
    ("huge-numbers.csv", [], "non-finite"),
    ("long-line.csv", [], "long-line.csv:2: not readable as CSV"),
    ("mass-zero.csv", [], "mass must be > 0 kg"),
    ("v0-zero.csv", [], "v0 must be > 0 m/s"),
    ("ev5-no-instrumentation/t1.EV5", ["--curve", "1"], "INSTRUMENTATION section is missing"),
    ("ev5-no-instrumentation/t1.001", [], None),
    ("ev5-empty-instrumentation/t1.EV5", ["--curve", "1"], "INSTRUMENTATION section is empty"),
    ("ev5-latin1/t1.EV5", ["--curve", "1"], None),
    ("ev5-bad-curve/t1.001", [], "t1.001:2: '0.1 x' is not a row of numbers"),
    ("mme-good/Channel", ["--channel", "1"], None),
    ("mme-channel-not-a-number/Channel", ["--channel", "1"], "t.chn:2: channel number '0x1'"),
    ("mme-zero-interval/Channel/t.001", [], "'Sampling interval' must be a positive"),
    ("@utf16-bom.csv", [], None),
    ("@utf16-no-bom.csv", [], "is not a text file"),
    ("@random.csv", [], "is not a text file"),
    ("@nul.csv", [], "is not a text file"),
    ("@huge.csv", [], "larger than the 50 MB"),
    ("@fifo.csv", [], "not a regular file"),
    ("@folder.csv", [], "choose a channel"),
    ("@ev5-header-folder/h.EV5", ["--curve", "1"], "is a folder"),
    ("@ev5-header-folder/h.001", [], "is a folder"),
    ("@ev5-binary-curve/h.001", [], "is not a text file"),
    ("@mme-channel-folder/Channel", ["--channel", "001"], "is a folder"),
    ("@mme-binary-list/Channel", ["--channel", "1"], "is not a text file"),
]
# Readable files whose samples are unusual: fit and compare run their simulations on them.
# The other readable files only differ from tab.csv in their format, and are shown to read
# the same samples (test_awkward_formats_read_the_same_samples), so fit and compare on them
# would repeat tab.csv's run.
FIT_REFUSED = {"never-stops.csv", "absurd-rate.csv"}  # fit and compare: exit 1, said why
CONTENT = {"tab.csv", "ms2-read-as-g.csv", "never-stops.csv", "absurd-rate.csv", "no-t0-sample.csv"}
# read, but their figures or their contents call for a warning
WARNS = {
    "ms2-read-as-g.csv": "check --accel-unit",
    "never-stops.csv": "the velocity never reaches 0 in the record",
}


def path_of(name: str, made: Path) -> Path:
    return made / name[1:] if name.startswith("@") else DATA / name


@pytest.mark.parametrize(
    "name, options, refusal", PULSES, ids=[f"{n}{''.join(o)}" for n, o, _ in PULSES]
)
def test_pulse_readers(name, options, refusal, made, tmp_path):
    path = path_of(name, made)
    for command, argv in commands(path, *options, tmp=tmp_path).items():
        simulates = command not in ("pulse", "crush-curve") and refusal is None
        if simulates and name not in CONTENT:
            continue
        code, out, err = run(argv, traced=not simulates)
        if refusal is not None:
            assert code == 2 and refusal in err, (command, err)
        elif name in FIT_REFUSED and command == "fit":
            # a record that never reaches the maximum crush has no fit: exit 1, one line
            assert code == 1 and err.count("netsim: error") == 1, (command, err)
        else:
            assert code == 0, (command, err)
        if name in WARNS:
            assert "netsim: warning: " in err and WARNS[name] in err, (command, err)


def test_compare_on_a_pulse_without_t0(tmp_path):
    """The t_eval defect of issue 7 item 1, reached from real data (issue 8 item 11)."""
    code, _, err = run(commands(DATA / "no-t0-sample.csv", tmp=tmp_path)["compare"], traced=False)
    assert code == 0, err


def reference():
    """The samples all awkward formats hold: tab.csv's, in s and g."""
    return read_pulse(DATA / "tab.csv")


@pytest.mark.parametrize(
    "name",
    [
        "latin1.csv",
        "no-header.csv",
        "semicolon-decimal-comma.csv",
        "spaces.csv",
        "adams-time-name.csv",
        "@utf16-bom.csv",
        "ev5-no-instrumentation/t1.001",
        "ev5-latin1/t1.EV5",
    ],
)
def test_awkward_formats_read_the_same_samples(name, made):
    """Each of these holds the samples of tab.csv, in g and s: they must read alike."""
    kw = {"curve": 1} if name.endswith(".EV5") else {}
    p, ref = read_pulse(path_of(name, made), **kw), reference()
    assert np.array_equal(p.t, ref.t) and np.allclose(p.a, ref.a, rtol=1e-12)
    assert ref.t[0] == pytest.approx(-0.004) and ref.dt == pytest.approx(5e-4)


def test_isomme_channel_by_number_or_code():
    folder = DATA / "mme-good" / "Channel"
    a = read_pulse(folder, channel="1")
    assert np.array_equal(a.a, read_pulse(folder, channel="001").a)
    assert np.array_equal(a.a, read_pulse(folder, channel="10VEHC0000ACXP").a)
    assert np.allclose(a.a, reference().a, atol=1e-5)  # the channel file has 6 decimals in g


# -- results CSVs: netsim plot ------------------------------------------------------------------
RESULTS = [
    ("results-latin1.csv", "car.x", None),
    ("@results-utf16.csv", "car.x", None),
    ("@results-binary.csv", "car.x", "is not a text file"),
    ("results-ragged.csv", "car.x", "results-ragged.csv:3: 1 value(s)"),
    ("results-text.csv", "car.x", "results-text.csv:2: 'zero' is not a number"),
    ("results-header-only.csv", "car.x", "needs a header row and at least one data row"),
    ("results-no-t.csv", "car.x", "no 't' column"),
    ("results-repeated-names.csv", "car.x", "repeated column name"),
    ("long-line.csv", "a", "not readable as CSV"),
    ("empty.csv", "a", "needs a header row"),
    ("@huge.csv", "a", "larger than the 50 MB"),
    ("@fifo.csv", "a", "not a regular file"),
    ("@folder.csv", "a", "is a folder"),
]


@pytest.mark.parametrize("name, column, refusal", RESULTS, ids=[n for n, _, _ in RESULTS])
def test_plot_readers(name, column, refusal, made, tmp_path):
    out = tmp_path / "fig.png"
    code, _, err = run(["plot", str(path_of(name, made)), "--y", column, "--out", str(out)])
    if refusal is not None:
        assert code == 2 and refusal in err, err
        assert not out.exists()
    else:
        assert code == 0 and out.stat().st_size > 1000, err


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads files without read permission")
def test_unreadable_files(tmp_path):
    for name in ("p.csv", "h.EV5"):
        p = tmp_path / name
        p.write_text((DATA / "tab.csv").read_text())
        p.chmod(0)
        code, _, err = run(["pulse", str(p), "--curve", "1"])
        assert code == 2 and "Permission denied" in err
