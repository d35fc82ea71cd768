"""Crash pulses: reading test data, CFC filtering, integration and key figures."""

from netsim.pulse.filters import butterworth, cfc_filter
from netsim.pulse.io import Pulse, read_pulse
from netsim.pulse.metrics import Analysis, analyse

__all__ = ["Analysis", "Pulse", "analyse", "butterworth", "cfc_filter", "read_pulse"]
