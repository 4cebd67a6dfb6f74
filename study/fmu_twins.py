"""The controller FMUs as the campaigns' systems run them: each records what its Python slave records.

The all-FMU loops (``study/systems/*-fmu.toml``) give the Python-slave systems' records bit for bit,
but two things of the Python slaves' *metadata* are not in an FMU's: the region controllers'
band in force (``fmus.controller.band``, which :func:`uvcosim.study.metrics.run_settings` reads to
judge the run against its own band, eq. 51) and the run monitor's counts. The campaign systems
(``study/systems/campaign/*.toml``) therefore run the controller FMU through the classes below,
which add the band to the FMU's metadata, and keep the run monitor
(:class:`uvcosim.study.monitor.RunMonitor`, C kernel) beside the FMUs, so that a case's metrics
(and the campaign's table) are value for value those of the Python-slave system
(``tests/test_campaign_fmu_systems.py``).

A system file names them with ``python = "uvcosim.study.fmu_twins:RegionTrackingControllerFmu"``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from uvcosim.cosim.slaves.fmu import FmuSlave

BAND = ("rho_0", "rho_inf", "mu_rho", "eps1")


class _BandedControllerFmu(FmuSlave):
    """A controller FMU whose metadata holds ``band`` as the Python slave's
    (:meth:`uvcosim.controllers.filtered_backstepping.FilteredBacksteppingSlave.metadata`)."""

    MODEL = ""  # the builtin FMU's model identifier

    def __init__(self, name: str):
        from uvcosim.fmu_controllers.build import ensure_fmu
        super().__init__(name, ensure_fmu(self.MODEL, 2))
        self._band_given: dict[str, Any] = {}

    def set_parameter(self, name: str, value: Any, where: str = "the system") -> None:
        super().set_parameter(name, value, where)
        if name in BAND:
            self._band_given[name] = value

    @property
    def p(self) -> dict:
        """The band in force, as a Python controller slave's ``p`` holds it: the run monitor judges
        against the controller's band (:meth:`uvcosim.study.monitor.RunMonitor.bind_sources`)."""
        return {name: [float(x) for x in np.broadcast_to(
            np.asarray(self._band_given.get(name, self.ports[name].start), dtype=float), (6,))] for name in BAND}

    def metadata(self) -> dict:
        meta = super().metadata()
        meta["band"] = {name: [float(x) for x in np.broadcast_to(
            np.asarray(self._band_given.get(name, self.ports[name].start), dtype=float), (6,))]
            for name in BAND}
        return meta


class RegionTrackingControllerFmu(_BandedControllerFmu):
    """``builtin:RegionTrackingController`` (the proposed controller, eq. 37) recording its band."""

    MODEL = "RegionTrackingController"


class BacksteppingControllerFmu(_BandedControllerFmu):
    """``builtin:BacksteppingController`` (eqs. 54-55) recording its band."""

    MODEL = "BacksteppingController"


class NoiseAwareRegionControllerFmu(_BandedControllerFmu):
    """``builtin:NoiseAwareRegionController`` (the proposed controller's variant for real sensors) recording its band."""

    MODEL = "NoiseAwareRegionController"


SYSTEMS_DIR = Path(__file__).resolve().parent / "systems"
FMU_LOOPS = ("proposed", "backstepping", "conventional")


def fmu_loop_for(controller: str, overrides=()) -> Path | None:
    """The monitored FMU loop (``study/systems/<controller>-fmu-monitored.toml``) that gives the
    Python-slave system ``<controller>.toml``'s records and metrics with the ``--set`` texts
    ``overrides``, or None where it would not: a controller without one, or an override of a slave
    the FMU loop does not have or runs differently (only the plant's parameters are the same FMU's
    in both; e.g. ``thrust_to_observer.source`` and ``actuation_delay.steps`` need the Python system)."""
    if controller not in FMU_LOOPS or any(not str(text).startswith("plant.") for text in overrides):
        return None
    return SYSTEMS_DIR / f"{controller}-fmu-monitored.toml"
