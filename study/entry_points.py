"""What the study lends the master through entry points (``pyproject.toml``, :mod:`uvcosim.cosim.system.registry`).

Kept light: the master imports this module to list ``uvcosim --help``; the study's modules are
imported only when a command runs.
"""
from __future__ import annotations

from pathlib import Path

SYSTEMS_DIR = Path(__file__).resolve().parent / "systems"
CAMPAIGNS_DIR = Path(__file__).resolve().parent / "campaigns"


def proposed_system() -> Path:
    """``builtin:proposed``: the paper's scenario with the proposed region tracking controller."""
    return SYSTEMS_DIR / "proposed.toml"


def backstepping_system() -> Path:
    """``builtin:backstepping``: the paper's scenario with the observer-based backstepping controller."""
    return SYSTEMS_DIR / "backstepping.toml"


def conventional_system() -> Path:
    """``builtin:conventional``: the paper's scenario with the conventional region controller."""
    return SYSTEMS_DIR / "conventional.toml"


def noise_aware_ekf_system() -> Path:
    """``builtin:noise_aware_ekf``: the noise-aware variant on the coupled navigation EKF (issue 27)."""
    return SYSTEMS_DIR / "noise_aware_ekf.toml"


def noise_aware_ekf_fmu_system() -> Path:
    """``builtin:noise_aware_ekf-fmu``: the same loop with the plant, path, EKF and controller as FMUs (issue 27)."""
    return SYSTEMS_DIR / "noise_aware_ekf-fmu.toml"


def proposed_fmu_system() -> Path:
    """``builtin:proposed-fmu``: the proposed loop with every slave an FMU (controller-side FMUs)."""
    return SYSTEMS_DIR / "proposed-fmu.toml"


def backstepping_fmu_system() -> Path:
    """``builtin:backstepping-fmu``: the backstepping loop with every slave an FMU."""
    return SYSTEMS_DIR / "backstepping-fmu.toml"


def conventional_fmu_system() -> Path:
    """``builtin:conventional-fmu``: the conventional loop with every slave an FMU."""
    return SYSTEMS_DIR / "conventional-fmu.toml"


def proposed_digital_fmu_system() -> Path:
    """``builtin:proposed-digital-fmu``: the proposed loop with the digital controller as one FMU."""
    return SYSTEMS_DIR / "proposed-digital-fmu.toml"


def reproduce_command(argv: list[str] | None = None) -> int:
    """run the paper's six co-simulations and write metrics, tables and figures"""
    from uvcosim.study.reproduce import main
    return main(argv)


def campaign_command(argv: list[str] | None = None) -> int:
    """run a campaign of co-simulations (seeds, parameters, model mismatch) locally or on Dask"""
    from uvcosim.study.campaign_run import main
    return main(argv)


def table2_campaign() -> Path:
    """``builtin:table2``: Table 2 (with noise) over 100 noise and current seeds, three controllers."""
    return CAMPAIGNS_DIR / "table2.toml"


def mismatch_campaign() -> Path:
    """``builtin:mismatch``: the proposed controller with the plant's mass, added mass and damping off by +-20 %."""
    return CAMPAIGNS_DIR / "mismatch.toml"


def latency_campaign() -> Path:
    """``builtin:latency``: the three controllers with the position fix 0 to 1 s late (20 Hz, no noise)."""
    return CAMPAIGNS_DIR / "latency.toml"


def table3_campaign() -> Path:
    """``builtin:table3``: the three controllers and the variant on the EKF under each sensing case (issue 27)."""
    return CAMPAIGNS_DIR / "table3.toml"
