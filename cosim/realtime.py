"""Real-time pacing and the per-step timing report (HIL-style execution).

Contract with the master (``cosim.algorithm`` and ``cosim.run_cli``); keep these names:

- ``add_arguments(parser)``: adds ``--real-time[=RTF]``, ``--overrun {catchup,skip}``,
  ``--rt-strict N``, ``--spin-us``, ``--timing``, ``--timing-steps`` to ``uvcosim run``.
- ``hooks_from_args(args, step_ns) -> list``: the algorithm hooks (pacer, timing monitor) that
  the options ask for; an empty list when none are asked for.
- ``finish(args, hooks, output_dir) -> None``: after the run (also a failed one): writes
  ``timing.json`` (and the per-step CSV) beside the results and prints a short summary.

A hook is an object with any of ``on_start(algorithm)``, ``before_step(k)``,
``after_step(k, slave_ns)``, ``on_stop()``; ``wants_slave_timing = True`` makes the algorithm
measure per-slave execution time (``slave_ns``: int64 array, one entry per slave in stepping
order) at every step.
"""
from __future__ import annotations


def add_arguments(parser) -> None:
    """Placeholder until pacing lands: no real-time options yet."""


def hooks_from_args(args, step_ns: int) -> list:
    return []


def finish(args, hooks, output_dir) -> None:
    return None
