"""Where the time of the all-FMU loop goes (issue 15 point 6): the FMUs' own arithmetic, the ctypes
calls, the master.

Three loops over the same FMUs of a system file (default ``builtin:proposed-fmu``), each making
the same FMI calls in the same order as our master (``uvcosim.cosim.algorithm.fixed_step.FixedStepAlgorithm``'s own
transfer plan (``_plan_spec``): per communication point, for each slave in the master's order, fmi2SetReal of
each incoming connection and one fmi2GetReal of all its Real outputs; the feedback transfers;
then fmi2DoStep on every slave):

- ``C``: ``fmu_loop_driver.c``, compiled here, a straight C loop: the floor of ANY master (what
  the FMUs themselves cost with nothing around them);
- ``python calls``: the FmuSlave methods called in straight-line Python (no master: the floor of a
  Python master over our FmuSlave);
- ``master``: ``FixedStepAlgorithm.run`` without observers or hooks (what ``uvcosim run`` does
  without its recorders).

Prints CPU time per step of each (``time.process_time``; the C driver reads
CLOCK_PROCESS_CPUTIME_ID) and checks that the C loop ends on the same outputs as the Python loop,
bit for bit. ``--callgrind`` runs each under ``valgrind --tool=callgrind`` twice (two step counts,
so that loading and set-up cancel) and prints instructions per step: of the whole loop, and of
each FMU's fmi2DoStep, fmi2GetReal and fmi2SetReal (inclusive), which a loaded machine does not
change. Usage::

    python benchmarks/fmu_loop_floor.py [--system builtin:proposed-fmu] [--steps 20000] [--callgrind]
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from uvcosim.cosim.algorithm.fixed_step import FixedStepAlgorithm  # noqa: E402
from uvcosim.cosim.slaves.fmu import FmuSlave  # noqa: E402
from uvcosim.cosim.system.registry import system_path  # noqa: E402
from uvcosim.cosim.formats.system_file import load_system  # noqa: E402

DRIVER = Path(__file__).resolve().parent / "fmu_loop_driver.c"


def compile_driver(out_dir: Path) -> Path:
    from uvcosim.fmi_layer.toolchain import compiler, fmi_include_dir
    exe = out_dir / "fmu_loop_driver"
    cmd = [compiler(), "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-O2", "-Wall", "-Wextra", "-Werror",
           f"-I{fmi_include_dir()}", "-o", str(exe), str(DRIVER), "-ldl"]
    subprocess.run(cmd, check=True)
    return exe


def _resolve(spec: str) -> Path:
    return Path(system_path(spec)) if spec.startswith("builtin:") else Path(spec)


def write_plan(system_file: Path, steps: int, work: Path) -> Path:
    """The C driver's plan: the FMUs (extracted into ``work``), their parameters as the system sets
    them, and the master's transfers after the first point (:func:`transfer_plan`)."""
    import fmpy
    loaded = load_system(system_file)
    algorithm = FixedStepAlgorithm(loaded.system, loaded.settings.step, loaded.settings.start, n_steps=steps)
    order = algorithm.order
    index = {id(s): i for i, s in enumerate(order)}
    pre, post = transfer_plan(algorithm)
    lines = [f"{len(order)} {steps} {loaded.settings.step!r}"]
    offsets = []
    for slave in order:
        if not isinstance(slave, FmuSlave) or slave.fmi_version != 2:
            raise SystemExit(f"fmu_loop_floor: slave {slave.name!r} is not an FMI 2.0 FMU")
        unzip = Path(fmpy.extract(str(slave.path), unzipdir=str(work / slave.name)))
        ident = slave.md.coSimulation.modelIdentifier
        lib = unzip / "binaries" / fmpy.platform / (ident + ".so")
        outputs = [fp for fp in slave._fmu_ports.values() if fp.port.causality == "output" and fp.fmi_type == "Real"]
        if len(outputs) != len([p for p in slave.ports.values() if p.causality == "output"]):
            raise SystemExit(f"fmu_loop_floor: slave {slave.name!r} has non-Real outputs")
        vrs, offset = [], {}
        for fp in outputs:
            offset[fp.port.name] = len(vrs)
            vrs += fp.vrs
        offsets.append(offset)
        params = []
        for kind, pvrs, values, fmi_type, _ in slave._pending.values():
            code = {"real": "r", "integer": "i", "boolean": "b"}[kind]
            params += [f"{code} {vr} {float(v)!r}" for vr, v in zip(pvrs, values)]
        lines.append(f"{lib} {ident} {slave.md.guid} {(unzip / 'resources').resolve().as_uri()} {len(vrs)} "
                     + " ".join(map(str, vrs)) + f" {len(params)} " + " ".join(params))
    transfers = []
    for phase, group in [(i, pre[i]) for i in range(len(order))] + [(-1, post)]:
        for src_slave, src_port, dst_slave, dst_port, elem in group:
            src, dst = index[id(src_slave)], index[id(dst_slave)]
            start = offsets[src][src_port] + (elem.start if elem is not None else 0)
            dst_vrs = order[dst]._fmu_ports[dst_port].vrs
            transfers.append(f"{phase} {src} {start} {len(dst_vrs)} {dst} " + " ".join(map(str, dst_vrs)))
    lines.append(str(len(transfers)))
    lines += transfers
    plan = work / "plan.txt"
    plan.write_text("\n".join(lines) + "\n")
    return plan


def transfer_plan(algorithm: FixedStepAlgorithm) -> tuple[list[list[tuple]], list[tuple]]:
    """The master's transfers at every point after t_0: for each slave in order, those before its
    evaluation, and those after all evaluations; each (source slave, source port, target slave,
    target port, element slice or None), as ``FixedStepAlgorithm`` plans them. The loops here
    make the same calls at t_0 too: a system whose first point differs (a lagged slave) is refused."""
    (pre_first, post_first), (pre, post) = algorithm._plan_spec
    if (pre_first, post_first) != (pre, post) or algorithm._delayed:
        raise SystemExit("fmu_loop_floor: the system's first point or delayed connections need a plan of their own")
    return pre, post


def python_calls(system_file: Path, steps: int) -> tuple[float, list]:
    """The master's FMI call sequence through the FmuSlave methods, in straight-line Python."""
    loaded = load_system(system_file)
    algorithm = FixedStepAlgorithm(loaded.system, loaded.settings.step, loaded.settings.start, n_steps=steps)
    system, h = loaded.system, loaded.settings.step
    assert not system.setup_slaves(0.0)
    pre, post = transfer_plan(algorithm)
    bound = lambda group: tuple((src.get_output, src_port, dst.set_input, dst_port, elem)  # noqa: E731
                                for src, src_port, dst, dst_port, elem in group)
    plan = [(s.update_outputs, bound(pre[i])) for i, s in enumerate(algorithm.order)]
    post = bound(post)
    steppers = [s.do_step for s in algorithm.order]
    c0 = time.process_time_ns()
    for k in range(steps):
        t = k * h
        for update, links in plan:
            for get, src, put, dst, elem in links:
                value = get(src)
                put(dst, value if elem is None else value[elem])
            update(t)
        for get, src, put, dst, elem in post:
            value = get(src)
            put(dst, value if elem is None else value[elem])
        for step in steppers:
            step(t, h)
    cpu = (time.process_time_ns() - c0) / max(steps, 1)
    finals = [[float(x) for p in s.ports.values() if p.causality == "output" for x in s.get_output(p.name)]
              for s in algorithm.order]
    system.terminate_slaves()
    return cpu, finals


def master(system_file: Path, steps: int) -> float:
    loaded = load_system(system_file, stop_time=steps * 0.001).prepare()
    s = loaded.settings
    algorithm = FixedStepAlgorithm(loaded.system, s.step, s.start, n_steps=s.n_steps)
    c0 = time.process_time_ns()
    result = algorithm.run()
    if not result.ok:
        raise SystemExit(f"fmu_loop_floor: the run failed: {result.message}")
    return (time.process_time_ns() - c0) / s.n_steps


def run_c(exe: Path, plan: Path, prefix=()) -> tuple[float, list]:
    proc = subprocess.run([*prefix, str(exe), str(plan)], capture_output=True, text=True, check=True)
    lines = proc.stdout.splitlines()
    cpu = float(lines[0].split()[1])
    finals = [[float(x) for x in line.split(":", 1)[1].split()] for line in lines[1:]]
    return cpu, finals


def _callgrind(cmd: list[str], out: Path) -> dict[str, int]:
    """Run ``cmd`` under callgrind; inclusive instructions per 'object:function' and the total."""
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", *cmd], check=True,
                   capture_output=True)
    text = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(out)], check=True,
                          capture_output=True, text=True).stdout
    costs: dict[str, int] = {}
    for line in text.splitlines():
        m = re.match(r"^\s*([\d,]+)\s+\(.*?\)\s+(\S.*?)\s*$", line) or re.match(r"^\s*([\d,]+)\s+(\S.*?)\s*$", line)
        if m and ":" in m[2]:  # 'file:function [object]': by name (the object shown varies between runs)
            key = m[2].partition(" [")[0]
            costs[key] = costs.get(key, 0) + int(m[1].replace(",", ""))
        if "PROGRAM TOTALS" in line:
            costs["TOTAL"] = int(line.split()[0].replace(",", ""))
    return costs


def per_step_callgrind(cmd_for, steps: tuple[int, int], work: Path, label: str) -> tuple[float, dict[str, float]]:
    a, b = (_callgrind(cmd_for(n), work / f"{label}.{n}.out") for n in steps)
    span = steps[1] - steps[0]
    per = {k: (b.get(k, 0) - a.get(k, 0)) / span for k in b}
    return per.pop("TOTAL"), per


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--system", default="builtin:proposed-fmu")
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--callgrind", action="store_true", help="instructions per step under valgrind")
    args = parser.parse_args()
    system_file = _resolve(args.system)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        exe = compile_driver(work)
        plan = write_plan(system_file, args.steps, work)
        c_cpu, c_final = run_c(exe, plan)
        py_cpu, py_final = python_calls(system_file, args.steps)
        m_cpu = master(system_file, args.steps)
        same = c_final == py_final
        print(f"{args.system}, {args.steps} steps at h = 1 ms, CPU time per communication step:")
        print(f"  C loop (the FMUs alone)      {c_cpu / 1e3:7.2f} us")
        print(f"  Python calls over FmuSlave   {py_cpu / 1e3:7.2f} us  (+{(py_cpu - c_cpu) / 1e3:.2f} us: the call path;"
              f" {py_cpu / c_cpu:.2f}x the C loop)")
        print(f"  our master                   {m_cpu / 1e3:7.2f} us  (+{(m_cpu - py_cpu) / 1e3:.2f} us: the master;"
              f" {m_cpu / c_cpu:.2f}x the C loop)")
        print(f"  the C loop's final outputs equal the Python loop's bit for bit: {same}")
        if not same:
            raise SystemExit("fmu_loop_floor: the C loop and the Python loop differ")
        if not args.callgrind:
            return
        if not shutil.which("valgrind"):
            raise SystemExit("fmu_loop_floor: valgrind is not installed")
        counts = (200, 1200)

        def c_cmd(n):
            p = write_plan(system_file, n, work / f"c{n}")
            return [str(exe), str(p)]

        def py_cmd(which):
            return lambda n: [sys.executable, __file__, "--inner", which, str(system_file), str(n)]

        results = {"C loop": per_step_callgrind(c_cmd, counts, work, "c"),
                   "Python calls": per_step_callgrind(py_cmd("calls"), counts, work, "calls"),
                   "our master": per_step_callgrind(py_cmd("master"), counts, work, "master")}
        print(f"instructions per communication step (callgrind, steps {counts[1]} minus {counts[0]}):")
        floor = results["C loop"][0]
        for label, (total, per) in results.items():
            print(f"  {label:<14} {total:10.0f} in all  ({total / floor:.2f}x the C loop)")
        # the FMUs share their FMI layer's function names (callgrind_annotate merges them across
        # objects): the layer as a whole, and each FMU's own kernel functions
        # (the FMUs call the kernels' _keep/_kept variants, the Python slaves the plain ones)
        names = [("all fmi2DoStep", ":fmi2DoStep"), ("all fmi2GetReal", ":fmi2GetReal"),
                 ("all fmi2SetReal", ":fmi2SetReal"), ("plant model_step", ":model_step"),
                 ("observer advance", (":uvn_observer_advance", ":uvn_observer_advance_kept")),
                 ("observer evaluate", (":uvn_observer_evaluate", ":uvn_observer_evaluate_keep")),
                 ("controller advance", (":uvn_controller_advance", ":uvn_controller_advance_kept")),
                 ("controller evaluate", (":uvn_controller_evaluate", ":uvn_controller_evaluate_keep")),
                 ("trajectory", ":uvn_trajectory_evaluate"),
                 ("ctypes calls", "callproc.c:_ctypes_callproc"), ("fastcall calls", ":call_values")]
        for label, (_, per) in results.items():
            found = {n: sum(v for k, v in per.items() if k.endswith(suffix)) for n, suffix in names}
            print(f"  {label}: " + ", ".join(f"{n} {v:.0f}" for n, v in found.items() if v))

if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "--inner":  # one loop, for callgrind
        which, system_file, steps = sys.argv[2], Path(sys.argv[3]), int(sys.argv[4])
        python_calls(system_file, steps) if which == "calls" else master(system_file, steps)
    else:
        main()
