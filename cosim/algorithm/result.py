"""How a run ended: :class:`RunResult`, what :meth:`FixedStepAlgorithm.run` returns and what
observers get in ``stop(result)`` (apart from the algorithm, so that the observer protocol can
name it without importing the algorithm)."""
from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["RunResult"]


@dataclass
class RunResult:
    """How a run ended.

    ``status`` is ``"completed"``, ``"failed"`` or ``"interrupted"`` (a slave that asks to end the
    simulation, :class:`uvcosim.cosim.system.slave.SimulationEnded`, completes the run early: ``ended_by``,
    ``ended_at``); ``steps_completed`` counts the
    steps k that finished completely (``do_step`` on every slave, then the ``after_step`` hooks); ``last_time`` is the last communication
    point whose outputs were evaluated and observed (None if not even t0 was reached).
    """

    status: str
    n_steps: int
    steps_completed: int
    last_time: float | None
    message: str = ""
    failed_slave: str | None = None
    failure_time: float | None = None
    exception: BaseException | None = field(default=None, repr=False)
    output_files: list = field(default_factory=list)
    wall_seconds: float = 0.0
    #: the slave that asked to end the simulation (a completed run that stopped early), and when
    ended_by: str | None = None
    ended_at: float | None = None
    #: which loop ran the steps: "native" (in C) or "python: <why not native>" (fixed_step, "The native loop")
    loop: str | None = None

    @property
    def ok(self) -> bool:
        return self.status == "completed"
