"""The cold start of `netsim simulate` (issue 11: at most 1.3 times `import scipy.integrate`):
it imports only what a simulation needs, and the names imported on first use still work."""

import os
import subprocess
import sys
from pathlib import Path

import netsim

ROOT = Path(__file__).resolve().parents[1]
MAXWELL = ROOT / "models" / "maxwell.yaml"
NOT_NEEDED = ("netsim.sweeps", "netsim.linearization", "netsim._version", "netsim.closed_forms")


def test_simulate_imports_neither_sweeps_nor_linearization_nor_the_metadata():
    code = (
        "import sys\n"
        "from netsim.cli import main\n"
        f"assert main(['simulate', {str(MAXWELL)!r}]) == 0\n"
        "print(' '.join(sorted(m for m in sys.modules if m.startswith('netsim'))))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    loaded = set(done.stdout.split("\n")[-2].split())
    assert "netsim.solve" in loaded
    assert not loaded & set(NOT_NEEDED)


def test_names_imported_on_first_use_are_the_modules_own():
    from netsim import closed_forms as cf
    from netsim.linearization import linearize
    from netsim.sweeps import sweep

    assert netsim.linearize is linearize and netsim.sweep is sweep
    assert netsim.closed_forms is cf
    assert isinstance(netsim.__version__, str) and netsim.__version__
    assert callable(netsim.reduce) and callable(netsim.assemble)  # the functions, not modules
    assert "sweep" in dir(netsim) and "__version__" in netsim.__all__
