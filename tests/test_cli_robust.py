"""The command line's edges: usage errors, --version, cut pipes, plugins, outputs, signals.

Issue 7 items 5, 6, 7 and "small things"; issue 8 items 11-14 and 17.
"""

import errno
import os
import signal
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import netsim
from netsim.cli import main
from netsim.elements import base
from netsim.errors import NetsimError, ReductionError

ROOT = Path(__file__).resolve().parents[1]
MAXWELL = ROOT / "models" / "maxwell.yaml"
PULSE = ROOT / "data" / "synthetic" / "maxwell-pole.csv"
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.startswith("netsim: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    return err


# -- errors keep their kind --------------------------------------------------------------------
def test_located_keeps_the_subclass_and_its_attributes():
    exc = ReductionError("no spring or damper holds it", ["loose", "joint"])
    moved = exc.located("model.yaml:4").located("run")
    assert type(moved) is ReductionError and moved.nodes == ["loose", "joint"]
    assert str(moved) == "run model.yaml:4: no spring or damper holds it"
    assert exc.where is None and str(exc) == "no spring or damper holds it"  # original intact
    with pytest.raises(ReductionError):
        raise moved


# -- --version ---------------------------------------------------------------------------------
def pyproject_version() -> str:
    tomllib = pytest.importorskip("tomllib")
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


def test_version(capsys, monkeypatch):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"netsim {pyproject_version()}"
    assert netsim.__version__ == pyproject_version()
    # a source tree that is not installed falls back to pyproject.toml
    import importlib.metadata

    from netsim import _version

    def not_installed(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "version", not_installed)
    assert _version._version() == pyproject_version()


# -- argparse errors: one line -----------------------------------------------------------------
@pytest.mark.parametrize(
    "argv, expected",
    [
        (["simulat", "x.yaml"], "invalid choice: 'simulat'"),
        (["simulate"], "required: model"),
        (["pulse", str(PULSE), "--cfc", "100"], "CFC 100 is not a channel class"),
        (["pulse", str(PULSE), "--cfc", "7"], "choose 60, 180, 600 or 1000"),
        (["pulse", str(PULSE), "--cfc", "180", "--butter", "3,300"], "not allowed with"),
        (["plot", "r.csv"], "required: --y"),
    ],
)
def test_usage_errors_are_one_line(capsys, argv, expected):
    assert main(argv) == 2
    err = one_line_error(capsys)
    assert expected in err and "--help" in err


# -- a cut pipe --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "argv",
    [["elements"], ["pulse", str(PULSE), "--json"], ["schema"]],
    ids=["elements", "pulse", "schema"],
)
def test_cut_pipe_exits_quietly(argv):
    """The reader goes away before netsim writes (`| head -1` that wins the race), 3 times."""
    for _ in range(3):
        proc = subprocess.Popen(
            [sys.executable, "-m", "netsim.cli", *argv],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            env=ENV,
        )
        proc.stdout.close()
        err = proc.stderr.read().decode()
        proc.stderr.close()
        assert proc.wait(timeout=60) == 141, err
        assert err == ""


def test_pipe_cut_after_the_first_line():
    proc = subprocess.Popen(
        [sys.executable, "-m", "netsim.cli", "elements"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=ENV,
    )
    assert proc.stdout.readline()
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.wait(timeout=60) in (0, 141) and err == ""


# -- plugins -----------------------------------------------------------------------------------
@pytest.fixture
def plugins(tmp_path, monkeypatch):
    """A distribution 'fakeplug' with a broken entry point, a rogue one and a good one."""
    import importlib

    dist = tmp_path / "fakeplug-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fakeplug\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(
        "[netsim.elements]\n"
        "broken = fakeplug_mod:Missing\n"
        "spring = fakeplug_mod:RogueSpring\n"
        "good = fakeplug_mod:Good\n"
    )
    (tmp_path / "fakeplug_mod.py").write_text(
        textwrap.dedent(
            """
            from netsim.elements.linear import Spring

            class RogueSpring(Spring):
                '''Pretends to be the built-in spring.'''
                type_name = "spring"

            class Good(Spring):
                '''A plugin spring.'''
                type_name = "plugin-good"
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.invalidate_caches()
    monkeypatch.setattr(base, "_REGISTRY", dict(base._REGISTRY))
    builtin_spring = base._REGISTRY["spring"]
    yield builtin_spring
    sys.modules.pop("fakeplug_mod", None)


def test_broken_and_colliding_plugins_are_skipped_with_a_warning(plugins, capsys, monkeypatch):
    for argv in (["elements"], ["schema"], ["validate", str(MAXWELL)], ["simulate", str(MAXWELL)]):
        monkeypatch.setattr(base, "_ENTRY_POINTS_LOADED", False)
        assert main(argv) == 0, argv
        out, err = capsys.readouterr()
        lines = err.splitlines()
        assert len(lines) == 2, err
        broken = next(ln for ln in lines if "broken" in ln)
        assert broken.startswith("netsim: warning: plugin 'broken = fakeplug_mod:Missing'")
        assert "(from fakeplug)" in broken and "AttributeError" in broken
        rogue = next(ln for ln in lines if "RogueSpring" in ln)
        assert "(from fakeplug) refused" in rogue and "'spring' is already taken" in rogue
    assert base.element_type("spring") is plugins  # the built-in stays
    assert base.element_type("plugin-good").__name__ == "Good"


# -- the Python API: units and typos -----------------------------------------------------------
def test_api_accepts_quantities_with_units():
    net = (
        netsim.Network("q")
        .mass("s", "250 kg", v0="35 km/h", x0="5 cm")
        .fixed("g")
        .spring("k", "s", "g", k="578 kN/m")
        .damper("c", "s", "g", c="1.5 kN*s/m")
    )
    assert net.nodes["s"].mass == 250.0
    assert net.nodes["s"].v0 == pytest.approx(35 / 3.6) and net.nodes["s"].x0 == pytest.approx(0.05)
    assert net.elements["k"].params["k"] == 578e3 and net.elements["c"].params["c"] == 1500.0
    with pytest.raises(NetsimError, match=r"node 's': mass: '250 m' has units of m"):
        netsim.Network().mass("s", "250 m")
    with pytest.raises(NetsimError, match=r"k: '5 kg' has units of kg .*expected N/m"):
        netsim.Network().mass("s", 1).fixed("g").spring("k", "s", "g", k="5 kg")
    with pytest.raises(NetsimError, match="v0 must be a number in m/s"):
        netsim.Network().mass("s", 1, v0=[1])


def test_api_node_typo_suggests_the_name():
    net = netsim.Network().mass("car", 873).fixed("pole")
    with pytest.raises(
        NetsimError, match=r"unknown node 'pol' \(did you mean 'pole'\? known: car, pole\)"
    ):
        net.spring("k", "car", "pol", k=1e5)


# -- outputs: checked before the run -----------------------------------------------------------
@pytest.fixture
def no_run(monkeypatch):
    """Make any simulation an error, to show a check happens before the work."""
    import netsim.solve

    def ran(*a, **k):
        raise AssertionError("the simulation ran before the output was checked")

    monkeypatch.setattr(netsim.solve, "simulate", ran)


def test_missing_output_folder_fails_before_the_run(tmp_path, capsys, no_run):
    for opt, name in (("--out", "r.csv"), ("--plot", "r.png")):
        out = tmp_path / "nodir" / name
        assert main(["simulate", str(MAXWELL), opt, str(out)]) == 2
        assert f"folder '{out.parent}' does not exist" in one_line_error(capsys)


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", str(MAXWELL), "--plot", "{tmp}/fig.txt"],
        ["pulse", str(PULSE), "--plot", "{tmp}/fig.txt"],
        ["pulse", str(PULSE), "--out", "{tmp}/p.json"],
        ["plot", "{tmp}/r.csv", "--y", "car.x", "--out", "{tmp}/fig.txt"],
    ],
)
def test_unsupported_suffix_fails_before_the_work(tmp_path, capsys, no_run, monkeypatch, argv):
    import netsim.pulse

    def analysed(*a, **k):
        raise AssertionError("the pulse was read before the output was checked")

    monkeypatch.setattr(netsim.pulse, "read_pulse", analysed)
    (tmp_path / "r.csv").write_text("t,car.x\n0,0\n1,1\n")
    assert main([a.format(tmp=tmp_path) for a in argv]) == 2
    assert "write ." in one_line_error(capsys)


def test_output_that_is_a_folder(tmp_path, capsys, no_run):
    folder = tmp_path / "r.csv"
    folder.mkdir()
    assert main(["simulate", str(MAXWELL), "--out", str(folder), "--force"]) == 2
    assert "is a folder" in one_line_error(capsys)
    assert folder.is_dir()


def test_folder_without_write_permission_fails_before_the_run(
    tmp_path, capsys, no_run, monkeypatch
):
    # root may write anywhere, so the refusal of the OS is played by os.access
    locked = tmp_path / "locked"
    locked.mkdir()
    real_access = os.access
    monkeypatch.setattr(
        os, "access", lambda p, mode: False if Path(p) == locked else real_access(p, mode)
    )
    assert main(["simulate", str(MAXWELL), "--out", str(locked / "r.csv")]) == 2
    assert "no permission to write in folder" in one_line_error(capsys)


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_read_only_folder(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        assert main(["simulate", str(MAXWELL), "--out", str(locked / "r.csv")]) == 2
        assert "no permission" in one_line_error(capsys)
    finally:
        locked.chmod(0o755)


def test_os_error_while_writing_is_one_line(tmp_path, capsys, monkeypatch):
    import tempfile

    def refuse(*a, **k):
        raise PermissionError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    out = tmp_path / "r.csv"
    assert main(["simulate", str(MAXWELL), "--out", str(out)]) == 2
    err = one_line_error(capsys)
    assert "cannot write" in err and "Read-only file system" in err and not out.exists()


def test_disk_full_during_the_write_leaves_nothing(tmp_path, capsys, monkeypatch):
    import netsim.results

    def full(self, path):
        Path(path).write_text("t,car")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(netsim.results.Results, "to_csv", full)
    assert main(["simulate", str(MAXWELL), "--out", str(tmp_path / "r.csv")]) == 2
    assert "No space left on device" in one_line_error(capsys)
    assert list(tmp_path.iterdir()) == []


# -- --force and special files -----------------------------------------------------------------
def test_force_refuses_a_fifo(tmp_path, capsys, no_run):
    fifo = tmp_path / "r.csv"
    os.mkfifo(fifo)
    assert main(["simulate", str(MAXWELL), "--out", str(fifo), "--force"]) == 2
    assert "FIFO" in one_line_error(capsys)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_force_writes_a_character_device_in_place(tmp_path, capsys):
    link = tmp_path / "r.csv"
    link.symlink_to(os.devnull)
    assert main(["simulate", str(MAXWELL), "--out", str(link), "--force"]) == 0
    assert link.is_symlink() and os.readlink(link) == os.devnull
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["r.csv"]


def test_force_keeps_the_mode_of_the_file_it_replaces(tmp_path, capsys):
    out = tmp_path / "r.csv"
    out.write_text("old")
    out.chmod(0o600)
    assert main(["simulate", str(MAXWELL), "--out", str(out), "--force"]) == 0
    assert stat.S_IMODE(out.stat().st_mode) == 0o600 and out.read_text().startswith("t,")


def test_force_through_a_symlink_replaces_its_target(tmp_path, capsys):
    target = tmp_path / "real.csv"
    target.write_text("old")
    link = tmp_path / "r.csv"
    link.symlink_to(target)
    assert main(["simulate", str(MAXWELL), "--out", str(link), "--force"]) == 0
    assert link.is_symlink() and target.read_text().startswith("t,")


def test_sigterm_during_a_write_is_an_interrupt(tmp_path):
    script = textwrap.dedent(
        """
        import os, signal, sys, time
        import netsim.results

        def slow(self, path):
            with open(path, "w") as fh:
                fh.write("t,car.x\\n0,")
                fh.flush()
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(20)

        netsim.results.Results.to_csv = slow
        from netsim.cli import main
        sys.exit(main(sys.argv[1:]))
        """
    )
    out = tmp_path / "r.csv"
    proc = subprocess.run(
        [sys.executable, "-c", script, "simulate", str(MAXWELL), "--out", str(out)],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=60,
    )
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip().endswith("netsim: interrupted") and "Traceback" not in proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_main_restores_the_sigterm_handler(capsys):
    before = signal.getsignal(signal.SIGTERM)
    assert main(["elements"]) == 0
    assert signal.getsignal(signal.SIGTERM) is before


def test_messages_escape_control_characters(tmp_path, capsys):
    p = tmp_path / "p.csv"
    p.write_text("t,a\x1b[31m\n" + "".join(f"{i * 1e-4},-1\n" for i in range(50)))
    assert main(["pulse", str(p), "--accel-col", "b"]) == 2
    err = one_line_error(capsys)
    assert "\x1b" not in err and "a\\x1b[31m" in err
