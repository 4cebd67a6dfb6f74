"""The RexROV plant as FMI 2.0 / FMI 3.0 co-simulation FMUs built from C sources.

``fmu_plant/rexrov.json`` is the single source of the vehicle's numbers.
"""
from importlib import metadata
from pathlib import Path

try:  # the FMU's modelDescription version is the project's (fmu_plant has no version of its own)
    __version__ = metadata.version("uvcosim")
except metadata.PackageNotFoundError:  # a bare checkout that was never installed
    __version__ = "0+unknown"

VEHICLE_FILE = Path(__file__).with_name("rexrov.json")
