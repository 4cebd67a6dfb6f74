"""What the controller-side FMUs lend the master through entry points (``pyproject.toml``,
:mod:`uvcosim.cosim.system.registry`): ``builtin:NAME`` and ``builtin:NAME_fmi3`` for each model of
:mod:`uvcosim.fmu_controllers.build`, built on demand (missing or older than their sources).

Kept light: the builder is imported only when an FMU is asked for. Each function takes ``force``
and ``output_dir`` for ``uvcosim build-fmu`` (:mod:`uvcosim.fmi_layer.command`).
"""
from __future__ import annotations

from pathlib import Path


def _ensure(name: str, fmi_version: int, force: bool = False, output_dir: Path | None = None) -> Path:
    from uvcosim.fmu_controllers.build import ensure_fmu
    return ensure_fmu(name, fmi_version, force=force, output_dir=output_dir)


def reference_trajectory_fmi2(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:ReferenceTrajectory``: the reference path as an FMI 2.0 co-simulation FMU."""
    return _ensure("ReferenceTrajectory", 2, force, output_dir)


def reference_trajectory_fmi3(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:ReferenceTrajectory_fmi3``: the same as an FMI 3.0 co-simulation FMU."""
    return _ensure("ReferenceTrajectory", 3, force, output_dir)


def nussbaum_observer_fmi2(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:NussbaumObserver``: the Nussbaum state observer (7)-(10), FMI 2.0."""
    return _ensure("NussbaumObserver", 2, force, output_dir)


def nussbaum_observer_fmi3(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:NussbaumObserver_fmi3``: the same, FMI 3.0."""
    return _ensure("NussbaumObserver", 3, force, output_dir)


def region_tracking_controller_fmi2(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:RegionTrackingController``: the proposed region tracking controller (37), FMI 2.0."""
    return _ensure("RegionTrackingController", 2, force, output_dir)


def region_tracking_controller_fmi3(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:RegionTrackingController_fmi3``: the same, FMI 3.0."""
    return _ensure("RegionTrackingController", 3, force, output_dir)


def backstepping_controller_fmi2(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:BacksteppingController``: the observer-based backstepping controller (54)-(55), FMI 2.0."""
    return _ensure("BacksteppingController", 2, force, output_dir)


def backstepping_controller_fmi3(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:BacksteppingController_fmi3``: the same, FMI 3.0."""
    return _ensure("BacksteppingController", 3, force, output_dir)


def high_gain_observer_fmi2(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:HighGainObserver``: the high-gain state observer (57), FMI 2.0."""
    return _ensure("HighGainObserver", 2, force, output_dir)


def high_gain_observer_fmi3(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:HighGainObserver_fmi3``: the same, FMI 3.0."""
    return _ensure("HighGainObserver", 3, force, output_dir)


def conventional_region_controller_fmi2(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:ConventionalRegionController``: the conventional region controller (56), FMI 2.0."""
    return _ensure("ConventionalRegionController", 2, force, output_dir)


def conventional_region_controller_fmi3(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:ConventionalRegionController_fmi3``: the same, FMI 3.0."""
    return _ensure("ConventionalRegionController", 3, force, output_dir)


def noise_aware_region_controller_fmi2(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:NoiseAwareRegionController``: the proposed controller's variant for real sensors (issue 14), FMI 2.0."""
    return _ensure("NoiseAwareRegionController", 2, force, output_dir)


def noise_aware_region_controller_fmi3(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:NoiseAwareRegionController_fmi3``: the same, FMI 3.0."""
    return _ensure("NoiseAwareRegionController", 3, force, output_dir)


def navigation_ekf_fmi2(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:NavigationEKF``: the coupled navigation EKF, each channel's fixes at their own times (issue 27), FMI 2.0."""
    return _ensure("NavigationEKF", 2, force, output_dir)


def navigation_ekf_fmi3(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:NavigationEKF_fmi3``: the same, FMI 3.0."""
    return _ensure("NavigationEKF", 3, force, output_dir)


def proposed_digital_controller_fmi2(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:ProposedDigitalController``: path, Nussbaum observer and region controller as one FMU, FMI 2.0."""
    return _ensure("ProposedDigitalController", 2, force, output_dir)


def proposed_digital_controller_fmi3(force: bool = False, output_dir: Path | None = None) -> Path:
    """``builtin:ProposedDigitalController_fmi3``: the same, FMI 3.0."""
    return _ensure("ProposedDigitalController", 3, force, output_dir)
