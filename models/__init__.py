"""The bundled model library (YAML files), installed as ``netsim.models``."""
