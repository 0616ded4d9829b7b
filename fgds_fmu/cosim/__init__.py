"""Co-simulation of the FMUs: a fixed-step master on fmpy and the SSP system files."""
from .master import CoSimError, CoSimulation

__all__ = ["CoSimError", "CoSimulation"]
