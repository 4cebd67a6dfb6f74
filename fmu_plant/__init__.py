"""The RexROV plant as FMI 2.0 / FMI 3.0 co-simulation FMUs built from C sources.

``fmu_plant/rexrov.json`` is the single source of the vehicle's numbers.
"""
from pathlib import Path

VEHICLE_FILE = Path(__file__).with_name("rexrov.json")
