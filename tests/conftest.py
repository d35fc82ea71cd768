import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))


def pytest_configure(config):
    # a test of many fits marks itself slow, so a quick run can leave it out: -m "not slow"
    config.addinivalue_line("markers", "slow: takes tens of seconds (deselect: -m 'not slow')")
