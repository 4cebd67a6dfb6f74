"""The fixed-step co-simulation algorithm: integer time, a defined exchange order, observers, hooks.

Time is the integer step count k; the communication point is t_k = t0 + k*h, computed from k
(never accumulated), and in integer nanoseconds ``k * step_ns`` for the real-time hooks.

One step k (k = 0 .. N-1) is, in this order:

1. hooks ``before_step(k)`` (a real-time pacer waits here for the wall clock to reach t_k);
2. for each slave in evaluation order (``System.evaluation_order``): copy every connected input
   whose source slave is already evaluated at t_k, then ``update_outputs(t_k)``;
3. copy the remaining connections (targets that do not read their input directly, fed from a
   slave evaluated later at t_k), so that every input holds its value at t_k;
4. observers ``observe(k, t_k)`` (the recorders: every output and input now belongs to t_k);
5. ``do_step(t_k, h)`` on every slave, inputs held over [t_k, t_k + h];
6. hooks ``after_step(k, slave_ns)``.

After step N-1, the outputs at t_N are evaluated (2, 3) and observed (4): results hold N + 1 rows
(before decimation). The one-step semantics: a slave without feedthrough shows at t_k the state
it reached from inputs held since t_{k-1}; a slave with feedthrough shows at t_k its response to
the inputs of t_k.

The exchange order (``exchange``, docs/exchange_order.md) is a choice:

- ``"gauss-seidel"`` (the default): as above; an input is set before its slave is evaluated when
  its source comes earlier in the evaluation order.
- ``"jacobi"``: at t_k (k >= 1) every slave is evaluated first, with its inputs still holding
  the values of t_{k-1}; then every connection is copied (step 3 only). A slave with feedthrough
  therefore shows at t_k its response to the inputs of t_{k-1}, and steps over [t_k, t_k + h]
  with the inputs of t_k: what an FMI-conforming master does. At t_0 the outputs are exchanged
  in the gauss-seidel order once (the initialization exchange), so that initial values propagate.

A connection with ``delay`` N >= 1 sets its target at t_k, before any slave is evaluated, to the
source's value of t_{k-N} (kept in a ring of N values); for k < N the target keeps its initial
value. FMU slaves with feedthrough take inputs before a ``do_step`` only if they declare that
they compute outputs from inputs set since the last ``do_step`` (``Slave.feedthrough_without_step``);
:func:`exchange_problems` says which do not.

The native loop
---------------
When every slave offers its exchange as C calls (``native_exchange()``: an FMU driven through the
fastcall extension, :mod:`uvcosim.cosim.slaves.fastcall`, or a slave with a C kernel that says how, such
as the run monitor), every connection copies float64 values without delay, and no hook watches the
steps, the steps after t_0 run in C (``Loop`` of the fastcall extension): the plan below is turned
once into a table of C operations (the get, set and copy of every transfer, the kernels' calls, in
the same order as here), the recorders append their rows in C into their own row blocks
(``native_observer``), other observers are called back from C. The point t_0 runs here in Python, and
so does every step where Python must act: a slave's step that C does not make (``python_steps``:
the run monitor's end of the start-up transient); C returns to Python for an FMI status above
warning, an FMU asking to end the run, a Python callback that raises, or a signal, and the failure is
reported with the same message as the Python loop's. The results are the Python loop's bit for
bit (the same C calls with the same values; tests/test_native_loop.py). ``FixedStepAlgorithm.loop``
and ``RunResult.loop`` say which loop ran and, for the Python loop, why;
``UVCOSIM_NATIVE_LOOP=0`` (or ``native=False``) keeps the Python loop.
"""
from __future__ import annotations

import os
import time
from typing import Any, Sequence

import numpy as np

from uvcosim.cosim.algorithm.observer import RunStart, run_start
from uvcosim.cosim.algorithm.result import RunResult as RunResult  # re-exported
from uvcosim.cosim.system.slave import SimulationEnded, SlaveError, input_buffer, output_store
from uvcosim.cosim.system.structure import Connection, ConfigurationError, System
from uvcosim.cosim.time import steps_between as steps_between  # re-exported

__all__ = ["EXCHANGES", "NATIVE_LOOP", "FixedStepAlgorithm", "RunResult", "exchange_problems", "lagged_slaves", "steps_between"]

#: The exchange orders (``[simulation] exchange``, ``uvcosim run --exchange``).
EXCHANGES = ("gauss-seidel", "jacobi")

#: ``FixedStepAlgorithm.loop`` of a run whose steps ran in C (module docstring, "The native loop").
NATIVE_LOOP = "native"

# the codes of the native loop's report (fmi_fastcall.c, LOOP_*)
_DONE, _EVAL_STATUS, _STEP_STATUS, _STEP_ENDED, _EVAL_RAISED, _OBSERVER_RAISED, _SIGNAL = range(7)


class _Failure(Exception):
    def __init__(self, slave: str | None, t: float, cause: BaseException, what: str = "slave"):
        self.slave, self.t, self.cause, self.what = slave, t, cause, what


def _describe(exc: BaseException) -> str:
    if isinstance(exc, SlaveError):
        return str(exc)
    text = str(exc)
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _hook_name(method) -> str:
    return f"hook {type(getattr(method, '__self__', method)).__name__}"


def lagged_slaves(system: System) -> dict[str, Connection]:
    """Slaves that must never get an input set between a ``do_step`` and the reading of their
    outputs: those with ``feedthrough_without_step`` False and an output that depends directly on
    an input fed by a connection without delay. Maps each to the first such connection."""
    lagged: dict[str, Connection] = {}
    for c in system.feedthrough_edges():
        slave = system.slaves[c.target.slave]
        if not getattr(slave, "feedthrough_without_step", True) and c.target.slave not in lagged:
            lagged[c.target.slave] = c
    return lagged


def exchange_problems(system: System, exchange: str) -> list[ConfigurationError]:
    """Why ``exchange`` cannot run ``system`` (empty list: it can). Gauss-Seidel on a slave of
    :func:`lagged_slaves` would read an output after setting an input without a ``do_step``, which
    FMI co-simulation leaves undefined; Jacobi never does that after t_0 (such a slave gets its
    inputs after its outputs were read, at t_0 too)."""
    if exchange not in EXCHANGES:
        return [ConfigurationError(f"exchange = {exchange!r} is not one of {', '.join(EXCHANGES)}", ("exchange",))]
    if exchange == "jacobi":
        return []
    problems = []
    for name, c in lagged_slaves(system).items():
        slave = system.slaves[name]
        outputs = sorted(o for o, ins in slave.feedthrough().items() if c.target.port in ins)
        what = f"FMU {slave.path.name!r}" if hasattr(slave, "path") else type(slave).__name__
        problems.append(ConfigurationError(
            f"slave '{name}' ({what}): output {outputs[0]} depends directly on input {c.target.port} "
            f"(fed by {c}), and the FMU does not declare that it computes outputs from inputs set after "
            "a doStep (vendor annotation <Tool name=\"uvcosim\"><FeedthroughOutputsWithoutStep/></Tool>). "
            "The gauss-seidel exchange would read that output after setting the input without a doStep, "
            "which FMI co-simulation does not define. Use exchange = \"jacobi\" (uvcosim run --exchange "
            "jacobi), or give that connection a delay >= 1", ("exchange", name, c)))
    return problems


class FixedStepAlgorithm:
    """Steps a :class:`System` on a fixed communication step.

    ``observers`` (watchers of the run, :class:`uvcosim.cosim.algorithm.observer.Observer`: ``start(run)``,
    ``observe(k, t)``, ``stop(result)``) and ``hooks`` (:class:`uvcosim.cosim.algorithm.observer.StepHook`:
    ``on_start(run)``, ``before_step(k)``, ``after_step(k, slave_ns)``, ``on_stop()``) are called
    only through those callbacks, each optional; ``run`` is the :class:`uvcosim.cosim.algorithm.observer.RunStart`
    of :meth:`run_start`. A hook with ``wants_slave_timing = True`` makes the loop measure each
    slave's time per step (``time.perf_counter_ns``; ``slave_ns`` is an int64 array in
    ``self.order``), otherwise ``slave_ns`` is None.

    ``run`` sets up every slave that is not set up yet (``System.set_up``); a slave already set
    up in the checking phase (``LoadedSystem.prepare``, for the start time of this run) is not set
    up again. Every slave set up is terminated when ``run`` ends.
    """

    def __init__(self, system: System, step: float, start: float = 0.0, stop: float | None = None,
                 n_steps: int | None = None, observers: Sequence[Any] = (), hooks: Sequence[Any] = (),
                 exchange: str = "gauss-seidel", native: bool | None = None):
        if n_steps is None:
            if stop is None:
                raise ValueError("give stop (s) or n_steps")
            n_steps = steps_between(float(start), float(stop), float(step))
        else:
            steps_between(float(start), float(start) + n_steps * float(step), float(step))
        self.system = system
        self.step = float(step)
        self.start = float(start)
        self.n_steps = int(n_steps)
        self.stop = self.start + self.n_steps * self.step
        self.step_ns = round(self.step * 1e9)
        self.start_ns = round(self.start * 1e9)
        self.observers = list(observers)
        self.hooks = list(hooks)
        self.order_names = system.check()
        self.order = [system.slaves[n] for n in self.order_names]
        problems = exchange_problems(system, exchange)
        if problems:
            raise problems[0]
        self.exchange = exchange
        #: None: the native loop where it can run (``UVCOSIM_NATIVE_LOOP=0``: never); False: never
        self.native = native
        #: which loop the last run took: "native", or "python: <why not native>"; None before a run
        self.loop: str | None = None
        self._build_plan()

    def time(self, k: int) -> float:
        """Communication point t_k in s, from the integer k."""
        return self.start + k * self.step

    def time_ns(self, k: int) -> int:
        return self.start_ns + k * self.step_ns

    # -- the transfer plan, computed once ------------------------------------------------
    def _build_plan(self) -> None:
        """Per point: for each slave in order, the transfers before its evaluation; the transfers
        after all evaluations; the delayed connections. ``_first`` at t_0, ``_rest`` after. A
        transfer is (source slave, source port, target slave, target port, element slice or None);
        :meth:`_bind_plan` turns them into the calls (or direct copies) a run makes."""
        position = {n: i for i, n in enumerate(self.order_names)}
        lagged = lagged_slaves(self.system)
        jacobi = self.exchange == "jacobi"
        pre_first: list[list[tuple]] = [[] for _ in self.order]
        pre_rest: list[list[tuple]] = [[] for _ in self.order]
        post_first: list[tuple] = []
        post_rest: list[tuple] = []
        self._delayed: list[tuple] = []
        for c in self.system.connections:
            src = self.system.slaves[c.source.slave]
            dst = self.system.slaves[c.target.slave]
            elem = None if c.source.index is None else slice(c.source.index, c.source.index + 1)
            if c.delay:
                ring = np.zeros((c.delay, dst.ports[c.target.port].size))
                self._delayed.append((src.get_output, c.source.port, dst.set_input, c.target.port, elem, ring,
                                      c.delay))
                continue
            transfer = (src, c.source.port, dst, c.target.port, elem)
            before = position[c.source.slave] < position[c.target.slave] and c.target.slave not in lagged
            (pre_first[position[c.target.slave]] if before else post_first).append(transfer)
            (pre_rest[position[c.target.slave]] if before and not jacobi else post_rest).append(transfer)
        self._plan_spec = ((pre_first, post_first), (pre_rest, post_rest))
        self._bind_plan()

    def _bind_plan(self) -> None:
        """The plan of :meth:`_build_plan` as the loop runs it, bound to the slaves as they are now.

        Called again once the slaves are set up (``setup`` may replace a slave's port arrays).
        Each transfer is a direct copy ``buffer[...] = store[port]`` when the target offers its
        input's array (``Slave.input_buffer``) and the source its outputs (``Slave.output_store``),
        else the calls ``put(dst_port, get(src_port))``, with the array's or the mapping's own
        method where only one side offers it: the same values, fewer Python calls per step."""
        stores = {name: output_store(slave) for name, slave in self.system.slaves.items()}

        def split(transfers) -> tuple[tuple, tuple]:
            direct, calls = [], []
            for src, src_port, dst, dst_port, elem in transfers:
                store = stores[src.name]
                buffer = input_buffer(dst, dst_port)
                if buffer is not None and store is not None:
                    direct.append((buffer, store, src_port, elem))
                    continue
                get = store.__getitem__ if store is not None else src.get_output
                if buffer is not None:
                    calls.append((get, src_port, buffer.__setitem__, Ellipsis, elem))
                else:
                    calls.append((get, src_port, dst.set_input, dst_port, elem))
            return tuple(direct), tuple(calls)

        plans = []
        for pre, post in self._plan_spec:
            plans.append(([(i, s.update_outputs, *split(pre[i])) for i, s in enumerate(self.order)], split(post)))
        self._plan_first, self._plan_rest = plans
        if self._plan_spec[0] == self._plan_spec[1]:
            self._plan_rest = self._plan_first

    # -- running -------------------------------------------------------------------------
    def run_start(self) -> RunStart:
        """What this algorithm announces to its observers and hooks (:class:`uvcosim.cosim.algorithm.observer.RunStart`)."""
        return run_start(self.start, self.step, self.n_steps, self.order_names)

    def run(self, steps: int | None = None) -> RunResult:
        """Run N steps (or ``steps`` of them); never raises for a slave failure or Ctrl-C: the
        result says how far the run got and why it stopped. Slaves are terminated at the end."""
        n_steps = self.n_steps if steps is None else min(int(steps), self.n_steps)
        result = RunResult("failed", n_steps, 0, None)
        wall0 = time.perf_counter()
        set_up: list = []
        started_observers: list = []
        started_hooks: list = []
        announced = self.run_start()
        befores = [h.before_step for h in self.hooks if hasattr(h, "before_step")]
        afters = [h.after_step for h in self.hooks if hasattr(h, "after_step")]
        timed = any(getattr(h, "wants_slave_timing", False) for h in self.hooks)
        progress = {"k": 0, "last": None}
        try:
            try:
                self._start_observers(announced, started_observers)  # first: a failing setup still leaves its record
                self._set_up_slaves(set_up)
                self._bind_plan()  # set up: the port arrays the direct copies use are final
                self._start_hooks(announced, started_hooks)
                native, why = self._native_exchanges(befores, afters, timed)
                self.loop = result.loop = NATIVE_LOOP if native else f"python: {why}"
                if native:
                    self._loop_native(native, n_steps, progress)
                else:
                    loop = self._loop_timed if timed else self._loop
                    loop(n_steps, befores, afters, progress)
                result.status = "completed"
                if "ended" in progress:
                    name, t_end, ended = progress["ended"]
                    result.ended_by, result.ended_at = name, t_end
                    result.message = f"slave '{name}' ended the simulation at t = {t_end:.9g} s: {ended}"
            except _Failure as f:
                result.failed_slave = f.slave
                result.failure_time = f.t
                result.exception = f.cause
                who = f"slave '{f.slave}'" if f.what == "slave" else f.what
                result.message = f"{who} at t = {f.t:.9g} s: {_describe(f.cause)}"
            except KeyboardInterrupt as e:
                result.status = "interrupted"
                result.exception = e
                t = self.time(progress["k"])
                result.failure_time = t
                result.message = f"interrupted by the user (Ctrl-C) at t = {t:.9g} s"
        finally:
            result.steps_completed = progress["k"] if result.status != "completed" or "ended" in progress else n_steps
            result.last_time = progress["last"]
            self._shutdown(set_up, started_hooks, started_observers, result)
            result.wall_seconds = time.perf_counter() - wall0
        return result

    def _start_observers(self, announced: RunStart, started: list) -> None:
        """``Observer.start`` of each observer; appends each started one to ``started``."""
        for obs in self.observers:
            if hasattr(obs, "start"):
                try:
                    obs.start(announced)
                except Exception as e:
                    raise _Failure(None, self.start, e, f"observer {type(obs).__name__}") from e
            started.append(obs)

    def _set_up_slaves(self, set_up: list) -> None:
        """Set up every slave not set up in the checking phase; appends each to ``set_up`` (to be terminated)."""
        bind = getattr(self.system, "_bind_sources", None)
        if callable(bind):  # which slave feeds which input, for the slaves that ask (the run monitor)
            bind()
        for slave in self.order:
            prepared_for = self.system.set_up.get(slave.name)
            if prepared_for is not None:  # set up in the checking phase: never twice
                set_up.append(slave)
                if prepared_for != self.start:
                    raise _Failure(slave.name, self.start, ValueError(
                        f"the slave was set up for start time {prepared_for!r} s, "
                        f"the run starts at {self.start!r} s"))
                continue
            self.system.set_up[slave.name] = self.start
            try:
                slave.setup(self.start)
            except BaseException as e:
                set_up.append(slave)  # terminate frees what a half-done setup made
                if isinstance(e, KeyboardInterrupt):
                    raise
                raise _Failure(slave.name, self.start, e) from e
            set_up.append(slave)

    def _start_hooks(self, announced: RunStart, started: list) -> None:
        """``StepHook.on_start`` of each hook; appends each started one to ``started``."""
        for h in self.hooks:
            if hasattr(h, "on_start"):
                try:
                    h.on_start(announced)
                except Exception as e:
                    raise _Failure(None, self.start, e, _hook_name(h.on_start)) from e
            started.append(h)

    def _shutdown(self, set_up, hooks, observers, result) -> None:
        """Terminate the slaves, stop the hooks, then the observers (which write what they hold).

        Each call runs even if an earlier one raised, Ctrl-C included: an in-memory recorder
        writes its rows only in ``stop``, so a Ctrl-C pressed during a slave's terminate must not
        skip it. A Ctrl-C here turns a completed run into an interrupted one.
        """
        problems = []
        interrupted = False

        def note_interruption() -> None:  # before the observers stop, so that their metadata says so
            nonlocal interrupted
            if interrupted and result.status == "completed":
                result.status = "interrupted"
                result.message = ("interrupted by the user (Ctrl-C) after the last step, while the run was "
                                  "shutting down (every row recorded)")
            elif interrupted:
                problems.append("Ctrl-C during shutdown, held until the results were written")
            interrupted = False

        # also the slaves prepared in the checking phase that a failure kept the run from reaching
        set_up = list(set_up) + [self.system.slaves[n] for n in self.system.set_up
                                 if all(s.name != n for s in set_up)]
        for slave in set_up:
            self.system.set_up.pop(slave.name, None)
            try:
                slave.terminate()
            except KeyboardInterrupt:
                interrupted = True
            except Exception as e:  # a failing terminate must not hide the run's own result
                problems.append(f"slave '{slave.name}' terminate: {_describe(e)}")
        for h in hooks:
            if hasattr(h, "on_stop"):
                try:
                    h.on_stop()
                except KeyboardInterrupt:
                    interrupted = True
                except Exception as e:
                    problems.append(f"hook {type(h).__name__}.on_stop: {_describe(e)}")
        note_interruption()
        for obs in observers:
            if hasattr(obs, "stop"):
                try:
                    obs.stop(result)
                except KeyboardInterrupt:
                    interrupted = True
                except Exception as e:
                    problems.append(f"observer {type(obs).__name__}: {_describe(e)}")
        note_interruption()
        if problems:
            if result.ok:
                result.status = "failed"
                result.message = "; ".join(problems)
            else:
                result.message += " (also: " + "; ".join(problems) + ")"

    def _evaluate(self, k: int, t: float, slave_ns=None) -> None:
        """Steps 2-4 of the module docstring at t_k."""
        order = self.order
        evaluate_plan, (post_direct, post_calls) = self._plan_rest if k else self._plan_first
        i = -1
        try:
            if self._delayed:
                self._delayed_in(k)
            if slave_ns is None:
                for i, update, direct, calls in evaluate_plan:
                    for buffer, store, src_port, elem in direct:
                        buffer[...] = store[src_port] if elem is None else store[src_port][elem]
                    for get, src_port, put, dst_port, elem in calls:
                        value = get(src_port)
                        put(dst_port, value if elem is None else value[elem])
                    update(t)
            else:
                clock = time.perf_counter_ns
                for i, update, direct, calls in evaluate_plan:
                    t0 = clock()
                    for buffer, store, src_port, elem in direct:
                        buffer[...] = store[src_port] if elem is None else store[src_port][elem]
                    for get, src_port, put, dst_port, elem in calls:
                        value = get(src_port)
                        put(dst_port, value if elem is None else value[elem])
                    update(t)
                    slave_ns[i] += clock() - t0
            i = -1
            for buffer, store, src_port, elem in post_direct:
                buffer[...] = store[src_port] if elem is None else store[src_port][elem]
            for get, src_port, put, dst_port, elem in post_calls:
                value = get(src_port)
                put(dst_port, value if elem is None else value[elem])
            if self._delayed:
                self._delayed_out(k)
        except KeyboardInterrupt:
            raise
        except Exception as e:
            if i < 0:  # a transfer after evaluation: blame the receiving side's set_input
                raise _Failure(None, t, e, "connection transfer") from e
            raise _Failure(order[i].name, t, e) from e
        for obs in self.observers:
            try:
                obs.observe(k, t)
            except KeyboardInterrupt:
                raise
            except Exception as e:
                raise _Failure(None, t, e, f"observer {type(obs).__name__}") from e

    # -- the native loop (module docstring) ----------------------------------------------------
    def _native_exchanges(self, befores, afters, timed) -> tuple[dict | None, str]:
        """({slave name: its native_exchange()}, "") where the native loop can run, else (None, why not)."""
        if self.native is False or (self.native is None and os.environ.get("UVCOSIM_NATIVE_LOOP", "1") == "0"):
            return None, "the native loop is switched off" + (
                " (UVCOSIM_NATIVE_LOOP=0)" if self.native is None else "")
        if befores or afters or timed:
            return None, "a hook watches the steps"
        if self._delayed:
            return None, "a connection has a delay"
        exchanges = {}
        for slave in self.order:
            method = getattr(slave, "native_exchange", None)
            exchange = method() if method is not None else None
            if exchange is None:
                return None, f"slave '{slave.name}' ({type(slave).__name__}) has no native exchange"
            exchanges[slave.name] = exchange
        if not any("module" in e for e in exchanges.values()):
            return None, "no slave brings the native loop's extension"
        for c in self.system.connections:
            out = exchanges[c.source.slave]["outputs"].get(c.source.port)
            inp = exchanges[c.target.slave]["inputs"].get(c.target.port)
            if out is None or inp is None or not out[2] or (inp[0] == "set" and not inp[-1]):
                return None, f"connection {c} is not a float64 transfer"
        return exchanges, ""

    def _native_ops(self, exchanges: dict) -> tuple[tuple, list]:
        """The evaluation of a point after t_0 as the C loop's operations (the plan of
        :meth:`_build_plan`, in its order), and per operation (blamed slave index or -1, the slave
        whose ``fail`` names the status, the function)."""
        ops, info = [], []

        def transfer(src, src_port, dst, dst_port, elem, blame):
            address, size, _ = exchanges[src.name]["outputs"][src_port]
            if elem is not None:
                address, size = address + 8 * elem.start, 1
            target = exchanges[dst.name]["inputs"][dst_port]
            if target[0] == "copy":
                ops.append((3, 0, None, None, None, 0, address, size, target[1], None, None, None, None, None, None))
                info.append((blame, dst.name, "copy"))
            else:
                _, version, fn, instance, vr, n_vr, n_values, name, _ = target
                ops.append((2, version, fn, instance, vr, n_vr, address, n_values,
                            None, None, None, None, None, None, None))
                info.append((blame, dst.name, name))

        pre, post = self._plan_spec[1]
        for i, slave in enumerate(self.order):
            for t in pre[i]:
                transfer(*t, i)
            for op, name in exchanges[slave.name]["evaluate"]:
                ops.append(op)
                info.append((i, slave.name, name))
        for t in post:
            transfer(*t, -1)
        return tuple(ops), info

    def _native_observers(self, exchanges: dict) -> tuple[tuple, list, list]:
        """The observers as the C loop calls them: a recorder's rows appended in C where every
        column it reads is a float64 output of a native slave, else ``observe`` called back."""
        specs, natives, keep = [], [], []
        for obs in self.observers:
            spec = obs.native_observer() if hasattr(obs, "native_observer") else None
            copies = []
            for slave, port, elem, column, n in (spec["readers"] if spec else ()):
                out = exchanges.get(slave, {}).get("outputs", {}).get(port)
                if out is None or not out[2]:
                    spec = None
                    break
                start = 0 if elem is None else elem.start
                copies.append((out[0] + 8 * start, column, n))
            if spec is None:
                specs.append((2, 1, None, 0, None, 0, obs.observe))
                continue
            table = np.array(copies, dtype=np.int64).reshape(-1, 3)
            keep.append(table)
            specs.append((1, spec["decimation"], spec["cursor"].ctypes.data, spec["width"],
                          table.ctypes.data if len(copies) else None, len(copies), spec["full"]))
            natives.append(spec)
        return tuple(specs), natives, keep

    def _loop_native(self, exchanges: dict, n_steps: int, progress: dict) -> None:
        """The run of the module docstring's "The native loop": t_0 here, the steps in C, the
        ``python_steps`` of the slaves here; failures as :meth:`_loop` reports them."""
        t0, h = self.start, self.step
        progress["k"] = 0
        self._evaluate(0, t0)
        progress["last"] = t0
        if not n_steps:
            return
        module = next(e["module"] for e in exchanges.values() if "module" in e)
        ops, op_info = self._native_ops(exchanges)
        observers, natives, keep = self._native_observers(exchanges)
        steps = tuple(exchanges[s.name]["step"] for s in self.order)
        report = np.zeros(4, dtype=np.int64)
        loop = module.Loop(t0, h, report.ctypes.data, ops, observers, steps)
        self._native_keep = keep  # the copy tables: alive as long as the loop that points into them
        advanced = [(i, e["advanced"]) for i, e in enumerate(exchanges[s.name] for s in self.order) if "advanced" in e]
        python_steps = sorted({k for e in exchanges.values() if "python_steps" in e
                               for k in e["python_steps"](t0, h, n_steps) if 0 <= k < n_steps})
        k = 0
        for stop in python_steps + [n_steps]:
            if k < stop and self._run_native(loop, report, k, stop, op_info, natives, advanced, progress):
                return
            if stop == n_steps:
                return
            if self._python_step(stop, progress):
                return
            k = stop + 1

    def _run_native(self, loop, report, k0: int, k1: int, op_info, natives, advanced, progress) -> bool:
        """C steps k0 .. k1-1; True if a slave ended the simulation (the run stops there)."""
        for spec in natives:
            spec["begin"]()
        raised: BaseException | None = None
        try:
            loop.run(k0, k1)
        except BaseException as e:  # KeyboardInterrupt too: the report says where
            raised = e
        finally:
            for spec in natives:
                spec["end"]()
        k, code, index, status = (int(x) for x in report)
        h, t0 = self.step, self.start
        t, t_next = t0 + k * h, t0 + (k + 1) * h
        done = k - k0 + (1 if code in (_EVAL_STATUS, _EVAL_RAISED, _OBSERVER_RAISED, _SIGNAL) else 0)
        for i, tell in advanced:  # the steps C ran without the slave's own do_step
            tell(done + (1 if code in (_STEP_STATUS, _STEP_ENDED) and i < index else 0))
        if code == _DONE:
            if raised is not None:  # not from a step: the loop's own arguments
                raise raised
            progress["k"], progress["last"] = k1, t0 + k1 * h
            return False
        if code in (_STEP_STATUS, _STEP_ENDED):
            progress["k"], progress["last"] = k, t
            name = self.order[index].name
            try:
                self._native_exchange_of(name)["step_outcome"](status, t)
                raise AssertionError(f"the native loop reported a doStep status {status} that is not a failure")
            except SimulationEnded as e:
                steppers = [s.do_step for s in self.order]
                self._end_early(k, t, index, e, steppers, progress, (), None)
                return True
            except KeyboardInterrupt:
                raise
            except Exception as e:
                raise _Failure(name, t, e) from e
        if code == _SIGNAL:
            progress["k"], progress["last"] = k + 1, t_next
            raise raised
        progress["k"], progress["last"] = k + 1, t
        if isinstance(raised, KeyboardInterrupt):
            raise raised
        if code == _OBSERVER_RAISED:
            raise _Failure(None, t_next, raised, f"observer {type(self.observers[index]).__name__}") from raised
        blame, who, function = op_info[index]
        if code == _EVAL_STATUS:
            raised = self._native_exchange_of(who)["fail"](function, status)
        if blame < 0:
            raise _Failure(None, t_next, raised, "connection transfer") from raised
        raise _Failure(self.order[blame].name, t_next, raised) from raised

    def _native_exchange_of(self, name: str) -> dict:
        return self.system.slaves[name].native_exchange()

    def _python_step(self, k: int, progress: dict) -> bool:
        """Step k and the point t_{k+1} in Python, as :meth:`_loop` makes them (no hooks: the native
        loop runs without); True if a slave ended the simulation."""
        h = self.step
        t = self.start + k * h
        steppers = [s.do_step for s in self.order]
        i = 0
        try:
            for i, do_step in enumerate(steppers):
                do_step(t, h)
        except KeyboardInterrupt:
            raise
        except SimulationEnded as e:
            self._end_early(k, t, i, e, steppers, progress, (), None)
            return True
        except Exception as e:
            raise _Failure(self.order[i].name, t, e) from e
        progress["k"] = k + 1
        t_next = self.start + (k + 1) * h
        self._evaluate(k + 1, t_next)
        progress["last"] = t_next
        return False

    def _delayed_in(self, k: int) -> None:
        """Delayed connections: each target gets the source's value of t_{k-N} (nothing for k < N)."""
        for get, src_port, put, dst_port, elem, ring, n in self._delayed:
            if k >= n:
                put(dst_port, ring[k % n])

    def _delayed_out(self, k: int) -> None:
        """Delayed connections: keep the source's value of t_k (its slot held t_{k-N}, used above)."""
        for get, src_port, put, dst_port, elem, ring, n in self._delayed:
            value = get(src_port)
            ring[k % n] = value if elem is None else value[elem]

    # Two loops on purpose: the untimed one is the hot path and pays for no clock read. What is not
    # the per-step body (the locals, the failure messages, the final point t_N) is shared below.
    def _loop(self, n_steps, befores, afters, progress) -> None:
        order, steppers, h, t0 = self._loop_locals()
        evaluate = self._evaluate
        for k in range(n_steps):
            t = t0 + k * h
            try:
                for f in befores:
                    f(k)
            except KeyboardInterrupt:
                raise
            except Exception as e:  # e.g. the pacer's --rt-strict abort: a failed run, not a crash
                raise _Failure(None, t, e, _hook_name(f)) from e
            progress["k"] = k
            evaluate(k, t)
            progress["last"] = t
            i = 0
            try:
                for i, do_step in enumerate(steppers):
                    do_step(t, h)
            except KeyboardInterrupt:
                raise
            except SimulationEnded as e:
                self._end_early(k, t, i, e, steppers, progress, afters, None)
                return
            except Exception as e:
                raise _Failure(order[i].name, t, e) from e
            try:
                for f in afters:
                    f(k, None)
            except KeyboardInterrupt:
                raise
            except Exception as e:
                raise _Failure(None, t, e, _hook_name(f)) from e
        self._final_point(n_steps, progress)

    def _loop_timed(self, n_steps, befores, afters, progress) -> None:
        order, steppers, h, t0 = self._loop_locals()
        evaluate = self._evaluate
        clock = time.perf_counter_ns
        slave_ns = np.zeros(len(order), dtype=np.int64)
        for k in range(n_steps):
            t = t0 + k * h
            try:
                for f in befores:
                    f(k)
            except KeyboardInterrupt:
                raise
            except Exception as e:
                raise _Failure(None, t, e, _hook_name(f)) from e
            progress["k"] = k
            slave_ns[:] = 0
            evaluate(k, t, slave_ns)
            progress["last"] = t
            i = 0
            try:
                for i, do_step in enumerate(steppers):
                    c0 = clock()
                    do_step(t, h)
                    slave_ns[i] += clock() - c0
            except KeyboardInterrupt:
                raise
            except SimulationEnded as e:
                self._end_early(k, t, i, e, steppers, progress, afters, slave_ns)
                return
            except Exception as e:
                raise _Failure(order[i].name, t, e) from e
            try:
                for f in afters:
                    f(k, slave_ns)
            except KeyboardInterrupt:
                raise
            except Exception as e:
                raise _Failure(None, t, e, _hook_name(f)) from e
        self._final_point(n_steps, progress)

    def _end_early(self, k: int, t: float, i: int, ended: SimulationEnded, steppers, progress: dict,
                   afters=(), slave_ns=None) -> None:
        """Slave i asked, in its do_step from t_k, to end the simulation. If it reached t_{k+1}, the
        other slaves finish their step and the point t_{k+1} is evaluated and observed (the last
        point); else the run ends at t_k, which is already observed."""
        name = self.order[i].name
        t_next = self.start + (k + 1) * self.step
        progress["ended"] = (name, t, ended)
        if ended.reached < t_next - 1e-9 * self.step:
            return
        j = i
        try:
            for j in range(i + 1, len(steppers)):
                steppers[j](t, self.step)
        except KeyboardInterrupt:
            raise
        except SimulationEnded:
            pass  # another slave asks the same at the same point
        except Exception as e:
            raise _Failure(self.order[j].name, t, e) from e
        try:  # the step is complete: its hooks run as after any step
            for f in afters:
                f(k, slave_ns)
        except KeyboardInterrupt:
            raise
        except Exception as e:
            raise _Failure(None, t, e, _hook_name(f)) from e
        progress["k"] = k + 1
        self._evaluate(k + 1, t_next)
        progress["last"] = t_next
        progress["ended"] = (name, t_next, ended)

    def _loop_locals(self) -> tuple:
        """What both loops bind to locals once: the slaves, their do_step, h [s] and t0 [s]."""
        return self.order, [s.do_step for s in self.order], self.step, self.start

    def _final_point(self, n_steps: int, progress: dict) -> None:
        """After step N-1: the outputs at t_N evaluated (steps 2-3) and observed (step 4)."""
        progress["k"] = n_steps
        t = self.start + n_steps * self.step
        self._evaluate(n_steps, t)
        progress["last"] = t
