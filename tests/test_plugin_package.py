"""The plugin package in examples/plugin/, installed by pip into a fresh virtual environment.

netsim and the plugin are installed from copies of their sources (so no build artefact lands in
the checkout) with ``--no-index --no-build-isolation --no-deps``: nothing is downloaded.  The
new environment has no pip and no packages of its own; a ``.pth`` file lists the site
directories of the interpreter running the tests, so pip, setuptools and netsim's dependencies
resolve there, while netsim itself and the plugin are imported from the new environment (the
tests check that).  Then the environment's python runs ``netsim elements`` and simulates
``examples/plugin/cubic-spring-pole.yaml``, whose results are checked against the closed form of
a mass on a hardening cubic (Duffing) spring.

The build needs setuptools >= 70.1 (or an older one with ``wheel``) in the running interpreter:
the ``test`` extra brings it.  Everything the run writes (pip's temporary files, pint's and
matplotlib's caches) goes under the test's temporary folder.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import venv
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import ellipj, ellipk

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "examples" / "plugin"
MODEL = "cubic-spring-pole.yaml"
DIST, MODULE, TYPE = "netsim-cubic-spring", "netsim_cubic_spring", "cubic-spring"
# The model file's values (SI), restated here so that the reference does not read the file.
MASS, V0, K1, K3 = 873.0, 9.86, 200e3, 2e6

# Build artefacts and caches of a working checkout, not part of the sources a clone has.
IGNORE = shutil.ignore_patterns(
    ".git", ".venv", "venv", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache",
    ".ruff_cache", ".mypy_cache", ".hypothesis", "out",
)  # fmt: skip


def _snapshot() -> tuple[list[str], list[str]]:
    """The checkout's top-level names and the plugin folder's files: what a build in place
    (build/, *.egg-info) would add to."""
    plugin = sorted(str(p.relative_to(PLUGIN)) for p in PLUGIN.rglob("*"))
    return sorted(os.listdir(ROOT)), plugin


def _build_backend_present() -> str | None:
    """Why the running interpreter cannot build the wheels offline (None: it can)."""
    try:
        version = importlib.metadata.version("setuptools")
    except importlib.metadata.PackageNotFoundError:
        version = None
    major_minor = tuple(int(n) for n in re.findall(r"\d+", version or "0")[:2])
    if version and (major_minor >= (70, 1) or importlib.util.find_spec("wheel")):
        return None
    return (
        f"setuptools {version or 'missing'} cannot build a wheel without the 'wheel' package: "
        "install the test extra (python -m pip install -e '.[test]', setuptools>=70.1)"
    )


class _Builder(venv.EnvBuilder):
    """EnvBuilder that remembers where the new interpreter is (bin/ or Scripts/)."""

    python: str = ""

    def post_setup(self, context) -> None:
        self.python = context.env_exe


def _run(cmd: list[str], env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A fresh virtual environment with netsim and the plugin installed by pip; yields
    ``(python, env, work folder, checkout snapshots before and after the install)``."""
    why = _build_backend_present()
    if why:
        pytest.fail(why)
    tmp = tmp_path_factory.mktemp("plugin")
    builder = _Builder(with_pip=False, symlinks=os.name != "nt", clear=True)
    try:
        builder.create(tmp / "venv")
    except Exception as exc:  # no venv support on this interpreter (e.g. a stripped-down build)
        message = f"cannot create a virtual environment here ({type(exc).__name__}: {exc})"
        if os.environ.get("CI"):
            pytest.fail(f"{message}; CI must run this test")
        pytest.skip(message)
    python = builder.python

    for folder in ("tmp", "cache", "mpl", "work"):
        (tmp / folder).mkdir()
    # The interpreter's own variables (PYTHONPATH points at a checkout in development) and
    # pip's (an index or find-links from the machine's configuration) must not leak in.
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "PIP_"))}
    env.update(
        PIP_CONFIG_FILE=os.devnull,
        PIP_DISABLE_PIP_VERSION_CHECK="1",
        PIP_NO_INPUT="1",
        PYTHONNOUSERSITE="1",
        TMPDIR=str(tmp / "tmp"),
        TEMP=str(tmp / "tmp"),
        TMP=str(tmp / "tmp"),
        XDG_CACHE_HOME=str(tmp / "cache"),  # pint's parsed-definitions cache
        MPLCONFIGDIR=str(tmp / "mpl"),
    )
    paths = _run(
        [python, "-c", "import json, sysconfig; print(json.dumps(sysconfig.get_paths()))"],
        env,
        tmp / "work",
    )
    assert paths.returncode == 0, paths.stderr
    purelib = Path(json.loads(paths.stdout)["purelib"])
    # Site directories only: not the checkout that PYTHONPATH or pytest put on sys.path.
    outer = [
        p
        for p in sys.path
        if os.path.basename(os.path.normpath(p)) in ("site-packages", "dist-packages")
        and os.path.isdir(p)
    ]
    assert outer, f"no site-packages directory on sys.path: {sys.path}"
    (purelib / "_netsim_test_outer_site.pth").write_text("\n".join(outer) + "\n")

    before = _snapshot()
    shutil.copytree(ROOT, tmp / "netsim-src", ignore=IGNORE, symlinks=True)
    shutil.copytree(PLUGIN, tmp / "plugin-src", ignore=IGNORE)
    pip = [python, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--no-index"]
    done = _run(
        [*pip, "--no-cache-dir", "-q", str(tmp / "netsim-src"), str(tmp / "plugin-src")],
        env,
        tmp / "work",
    )
    assert done.returncode == 0, f"pip install failed:\n{done.stdout}\n{done.stderr}"
    yield python, env, tmp, purelib, (before, _snapshot())


def test_pip_installs_netsim_and_the_plugin_into_the_new_environment(installed):
    python, env, tmp, purelib, _ = installed
    code = (
        "import importlib.metadata as md, json, netsim, " + MODULE + " as plugin\n"
        f"d = md.distribution({DIST!r})\n"
        "print(json.dumps({'entry_points': [[e.group, e.name, e.value] for e in d.entry_points],"
        " 'requires': d.requires, 'location': str(d.locate_file('')),"
        " 'group': [[e.name, e.value] for e in md.entry_points(group='netsim.elements')],"
        " 'netsim': netsim.__file__, 'plugin': plugin.__file__}))"
    )
    out = _run([python, "-c", code], env, tmp / "work")
    assert out.returncode == 0, out.stderr
    meta = json.loads(out.stdout)
    assert meta["entry_points"] == [["netsim.elements", TYPE, f"{MODULE}:CubicSpring"]]
    assert [TYPE, f"{MODULE}:CubicSpring"] in meta["group"]
    assert meta["requires"] == ["netsim>=0.1"]
    # Installed copies, not the checkout (nor an editable install pointing at it)
    for key in ("location", "netsim", "plugin"):
        assert Path(meta[key]).resolve().is_relative_to(purelib.resolve()), (key, meta[key])


def test_the_install_leaves_the_checkout_untouched(installed):
    before, after = installed[-1]
    assert after == before


def test_netsim_elements_and_schema_list_the_plugin_type(installed):
    python, env, tmp, _, _ = installed
    out = _run([python, "-m", "netsim.cli", "elements"], env, tmp / "work")
    assert out.returncode == 0, out.stderr
    assert "warning" not in out.stderr  # the entry point loads cleanly
    lines = out.stdout.splitlines()
    head = [i for i, line in enumerate(lines) if line.startswith(f"{TYPE}  ")]
    assert len(head) == 1, out.stdout
    i = head[0]
    assert lines[i].startswith(f"{TYPE}  (ports: from, to)  Hardening cubic spring")
    assert re.match(r"\s+k1\s+\[N/m\]", lines[i + 1]), lines[i + 1]
    assert re.match(r"\s+k3\s+\[N/m\^3\]", lines[i + 2]), lines[i + 2]
    schema = _run([python, "-m", "netsim.cli", "schema"], env, tmp / "work")
    assert schema.returncode == 0, schema.stderr
    assert f'"const": "{TYPE}"' in schema.stdout  # the model-file schema knows the type


def duffing(t: np.ndarray) -> dict[str, np.ndarray | float]:
    """Closed form of ``m x'' + k1 x + k3 x^3 = 0``, ``x(0) = 0``, ``x'(0) = V0``.

    With amplitude C, ``x(t) = C cn(w t - K | q)``, where ``w^2 = (k1 + k3 C^2) / m``, the
    parameter ``q = k3 C^2 / (2 (k1 + k3 C^2))`` and ``K = K(q)`` the complete elliptic integral
    of the first kind (the cn solution of the undamped hardening Duffing equation, e.g.
    I. Kovacic and M. J. Brennan, The Duffing Equation, Wiley 2011, ch. 2; substituting it with
    cn' = -sn dn, sn' = cn dn, dn' = -q sn cn gives the equation back).  C follows from energy,
    ``m V0^2 / 2 = k1 C^2 / 2 + k3 C^4 / 4``.  The crush peaks at ``K / w``, the mass is back at
    0 with velocity -V0 at ``2 K / w``.
    """
    C = np.sqrt((np.sqrt(K1**2 + 2 * K3 * MASS * V0**2) - K1) / K3)
    w = np.sqrt((K1 + K3 * C**2) / MASS)
    q = K3 * C**2 / (2 * (K1 + K3 * C**2))
    K = ellipk(q)
    sn, cn, dn, _ = ellipj(w * t - K, q)
    return {"C": C, "t_max": K / w, "x": C * cn, "v": -C * w * sn * dn}


def test_a_model_with_the_plugin_type_matches_the_duffing_closed_form(installed):
    python, env, tmp, _, _ = installed
    out_file = tmp / "work" / "cubic.json"
    cmd = [python, "-m", "netsim.cli", "simulate", str(PLUGIN / MODEL), "--out", str(out_file)]
    out = _run(cmd, env, tmp / "work")
    assert out.returncode == 0, out.stderr
    assert "warning" not in out.stdout + out.stderr
    res = json.loads(out_file.read_text())
    t, x, v = (np.array(res[k]) for k in ("t", "car.x", "car.v"))
    ref = duffing(t)
    C, t_max = ref["C"], ref["t_max"]
    assert t[-1] == pytest.approx(0.3) and t[-1] > 4 * t_max  # a whole period and more

    peak = res["summary"]["car"]
    assert peak["max_crush"] == pytest.approx(C, rel=1e-7)
    assert peak["t_max_crush"] == pytest.approx(t_max, abs=1e-7)
    assert peak["rebound_velocity"] == pytest.approx(-V0, rel=1e-7)
    assert peak["t_rebound"] == pytest.approx(2 * t_max, abs=1e-7)
    assert np.max(np.abs(x - ref["x"])) < 1e-6 * C
    assert np.max(np.abs(v - ref["v"])) < 1e-6 * V0
    # the element's force output is the law, and its stored energy closes the account
    f_ref = K1 * ref["x"] + K3 * ref["x"] ** 3
    assert np.max(np.abs(np.array(res["crush.f"]) - f_ref)) < 1e-5 * np.max(f_ref)
    e0 = 0.5 * MASS * V0**2
    e_stored_ref = 0.5 * K1 * x**2 + 0.25 * K3 * x**4
    assert np.max(np.abs(np.array(res["energy"]["stored"]) - e_stored_ref)) < 1e-12 * e0
    total = np.array(res["energy"]["kinetic"]) + np.array(res["energy"]["stored"])
    assert np.max(np.abs(total - e0)) < 1e-6 * e0
    assert res["info"]["energy_checked"] is True


# -- the element class itself, in this interpreter (no install needed) ----------------------------
@pytest.fixture
def cubic_spring(monkeypatch):
    """The plugin's CubicSpring class, imported from the source folder without writing
    __pycache__ there."""
    monkeypatch.setattr(sys, "dont_write_bytecode", True)
    path = PLUGIN / "src" / MODULE / "__init__.py"
    spec = importlib.util.spec_from_file_location(MODULE, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.CubicSpring


def test_law_jacobian_and_stored_energy_match_their_formulas(cubic_spring):
    # two instances in a chain 0 - 1 - 2, one of them linear (k3 = 0)
    k1, k3 = np.array([2e5, 1e3]), np.array([2e6, 0.0])
    el = cubic_spring(["a", "b"], np.array([[0, 1], [1, 2]]), {"k1": k1, "k3": k3}, 3)
    x = np.array([[0.3, -0.2, 0.0, 0.45], [0.1, 0.1, 0.25, -0.05], [0.0, 0.2, -0.1, 0.0]])
    d = el.A @ x
    z, t = np.zeros((2, 0, 4)), np.zeros(4)
    f = el.law(d, 0 * d, z, t)
    h = 1e-6
    dfd_numeric = (el.law(d + h, 0 * d, z, t) - el.law(d - h, 0 * d, z, t)) / (2 * h)
    dfd, dfr = el.law_jacobian(d, 0 * d, z, t)
    assert np.allclose(dfd, dfd_numeric, rtol=1e-8, atol=0)
    assert dfr == 0.0
    assert np.allclose(f, k1[:, None] * d + k3[:, None] * d**3, rtol=1e-14, atol=0)
    energy = [
        sum(quad(lambda s, i=i: k1[i] * s + k3[i] * s**3, 0.0, d[i, j])[0] for i in range(2))
        for j in range(4)
    ]
    assert np.allclose(el.stored_energy(x, z), energy, rtol=1e-12, atol=0)
    assert el.energy_accounted()
    assert el.dissipated_power(x, 0 * x, z, t) == 0.0
