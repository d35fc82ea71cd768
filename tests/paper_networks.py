"""The paper's networks built with the Python API (shared by the tests)."""

from netsim import Network


def spring_mass(k: float, m: float, v: float) -> Network:
    return Network("spring-mass").mass("car", m, v0=v).fixed("pole").spring("k", "car", "pole", k)


def kelvin(k: float, c: float, m: float, v: float) -> Network:
    return (
        Network("kelvin")
        .mass("car", m, v0=v)
        .fixed("pole")
        .spring("k", "car", "pole", k)
        .damper("c", "car", "pole", c)
    )


def maxwell(k: float, c: float, m: float, v: float) -> Network:
    return (
        Network("maxwell")
        .mass("car", m, v0=v)
        .node("joint")
        .fixed("pole")
        .damper("c", "car", "joint", c)
        .spring("k", "joint", "pole", k)
    )


def stiff_network() -> Network:
    """A 1 g mass between 1e6 N/m springs next to an 873 kg car (a 7 kHz mode)."""
    return (
        Network("stiff")
        .mass("car", 873.0, v0=9.86)
        .mass("tiny", 1e-3)
        .fixed("pole")
        .spring("k1", "car", "tiny", 1e6)
        .spring("k2", "tiny", "pole", 1e6)
    )
