"""User events, crush of an element, entry-point element types, progress bar, pandas."""

import sys
from types import SimpleNamespace

import numpy as np
import pytest
from paper_networks import maxwell, spring_mass

import netsim
from netsim import closed_forms as cf
from netsim.elements import base

K, M, V = 313878.0, 873.0, 9.86


@pytest.mark.parametrize("method", ["auto", "LSODA"])
def test_user_event_terminal(method):
    w = np.sqrt(K / M)
    reach = netsim.Event("reach", lambda t, s: s["car.x"] - 0.3, direction=1, terminal=True)
    res = netsim.simulate(spring_mass(K, M, V), 0.3, dt=1e-4, events=[reach], method=method)
    t_hit = np.arcsin(0.3 * w / V) / w
    assert res.events["reach"][0] == pytest.approx(t_hit, rel=1e-7)
    assert res.t[-1] <= t_hit + 1e-4  # the run stopped there


@pytest.mark.parametrize("method", ["auto", "Radau"])
def test_max_crush_of_an_element(method):
    """The spring of the Maxwell model peaks where its deflection rate falls through zero."""
    k, c = 578171.0, 19546.0
    res = netsim.simulate(
        maxwell(k, c, M, V), 0.3, dt=2e-5, max_crush_of=["car", "k"], method=method
    )
    t_spring = res.events["crush_peak:k"][0]
    k_max = int(np.argmax(res["k.d"]))
    assert t_spring == pytest.approx(res.t[k_max], abs=4e-5)
    # the spring force peaks when the car's deceleration does (zero-mass joint: equal forces)
    assert t_spring == pytest.approx(res.t[int(np.argmin(res["car.a"]))], abs=4e-5)
    assert res.max_crush("car")[1] == pytest.approx(cf.maxwell_max_crush(k, c, M, V)[1], rel=1e-7)


def test_unknown_max_crush_target():
    with pytest.raises(netsim.NetsimError, match="max crush of 'wheel'"):
        netsim.simulate(spring_mass(K, M, V), 0.1, max_crush_of=["wheel"])


def test_entry_point_element_type(monkeypatch):
    class Plugged(netsim.TwoNodeElement):
        """A spring from a third-party package."""

        type_name = "plugged-spring"
        parameters = (netsim.Parameter("k", "N/m", "stiffness", positive=True),)
        deflection_dependent = True

        def law(self, d, rate, z, t):
            return self.p["k"] * d

    ep = SimpleNamespace(name="plugged-spring", load=lambda: Plugged)
    import importlib.metadata

    monkeypatch.setattr(
        importlib.metadata,
        "entry_points",
        lambda group: [ep] if group == base.ENTRY_POINT_GROUP else [],
    )
    monkeypatch.setattr(base, "_ENTRY_POINTS_LOADED", False)
    monkeypatch.delitem(base._REGISTRY, "plugged-spring", raising=False)
    net = (
        netsim.Network()
        .mass("car", M, v0=V)
        .fixed("pole")
        .add("s", "plugged-spring", "car", "pole", k=K)
    )
    C, t_m = netsim.simulate(net, 0.2).max_crush("car")
    assert (C, t_m) == pytest.approx(cf.spring_mass_max_crush(K, M, V), rel=1e-9)
    assert "plugged-spring" in netsim.element_types()
    monkeypatch.delitem(base._REGISTRY, "plugged-spring")


def test_progress_bar_only_on_a_terminal(monkeypatch, capsys):
    from netsim import cli

    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)
    update, close = cli._progress(1.0)
    assert update is None
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    update, close = cli._progress(1.0)
    update(0.5)
    close()
    assert "simulating" in capsys.readouterr().err


def test_dataframe_when_pandas_is_there():
    pd = pytest.importorskip("pandas")
    df = netsim.simulate(spring_mass(K, M, V), 0.1, dt=1e-3).to_dataframe()
    assert isinstance(df, pd.DataFrame) and list(df.columns)[:2] == ["t", "car.x"]


def test_dataframe_without_pandas_says_so(monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(netsim.NetsimError, match="pip install pandas"):
        netsim.simulate(spring_mass(K, M, V), 0.1, dt=1e-3).to_dataframe()
