"""Per-case overhead of the campaign executors (issue 11: at most 5 % for 20 s cases; issue 29: 2 %).

    python benchmarks/bench_campaign.py [--cases 6] [--stop-time 20] [--dask]

The same cases (the proposed loop as builtin:table2 runs it, study/systems/proposed-fmu-monitored.toml,
noise on, different seeds, 20 s at 1 ms)
are run three ways, one at a time so that only the overhead differs:

  direct   uvcosim.study.campaign_run.run_case called in this process, one case after the other (the
           master, NPY records in a temporary directory, the metrics): the work itself;
  local:1  uvcosim campaign's driver with a one-worker process pool;
  dask:1   the driver with a one-worker Dask LocalCluster (with --dask, if distributed is installed);
  interleaved  (with --dask) the same cases on a local pool's worker and a Dask worker, alternating
           case by case so that both see the same load: the ratio of the two is what the Dask worker
           costs a case, the figure to read on a shared machine.

Overhead per case = (campaign wall time - direct wall time) / cases, and relative to the direct
time of a case. The campaign's wall time includes starting the pool or cluster, shipping the
task and its result, the resume store and the tables, but not the summary plots (written once
per campaign, not per case). Run it on a quiet machine: it prints what it measured, once.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import textwrap
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", type=int, default=6)
    p.add_argument("--stop-time", type=float, default=20.0)
    p.add_argument("--dask", action="store_true", help="also measure a one-worker Dask LocalCluster")
    args = p.parse_args()
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")

    from uvcosim.study import campaign_run
    from uvcosim.study.campaign import load_campaign

    from uvcosim.study.fmu_twins import fmu_loop_for
    FMU_LOOP = fmu_loop_for("proposed")  # noqa: N806 -- the system table2 runs
    root = Path(tempfile.mkdtemp(prefix="bench-campaign-"))
    path = root / "bench.toml"
    path.write_text(textwrap.dedent(f"""
        [campaign]
        stop_time = {args.stop_time!r}
        [systems]
        proposed = "{FMU_LOOP}"
        [conditions.with_noise]
        "plant.noise_enabled" = true
        [matrix.parameters]
        "plant.seed_noise" = {{ range = [2, {2 + args.cases}] }}
    """))
    campaign = load_campaign(path)
    cases, tasks, _ = campaign_run.prepare(campaign, None, None, None, None)

    campaign_run.run_case(tasks[cases[0].key])  # warm-up: imports, FMU load, native kernels built
    t0 = time.perf_counter()
    replies = [campaign_run.run_case(tasks[c.key]) for c in cases]
    walls, cpus = [r["wall_s"] for r in replies], [r["cpu_s"] for r in replies]
    direct = time.perf_counter() - t0
    per_case = direct / len(cases)
    print(f"{len(cases)} cases of the proposed loop, {args.stop_time:g} s at h = 1 ms, noise on")
    print(f"direct      {direct:7.2f} s  ({per_case:.3f} s per case; run_case's own wall "
          f"{min(walls):.3f}..{max(walls):.3f} s, CPU {sum(cpus) / len(cpus):.3f} s per case)")

    executors = ["local:1"]
    if args.dask:
        try:
            import distributed  # noqa: F401
            executors.append("dask:1")
        except ImportError:
            print("dask:1      skipped: distributed is not installed (pip install '.[dask]')")
    for spec in executors:
        out = root / spec.replace(":", "_")
        t0 = time.perf_counter()
        with open(os.devnull, "w") as quiet:
            campaign_run.run_campaign(load_campaign(path), out, spec, summary=False, stream=quiet)
        wall = time.perf_counter() - t0
        over = (wall - direct) / len(cases)
        print(f"{spec:<10}  {wall:7.2f} s  overhead {over:+.3f} s per case = {100 * over / per_case:+.1f} % "
              f"(all in: pool or cluster start and the worker's first imports included)")
        # steady state: from the first case's result to the last, the worker ran cases 2..N
        log = sorted(map(json.loads, (out / "log.jsonl").read_text().splitlines()), key=lambda e: e["t_s"])
        span = log[-1]["t_s"] - log[0]["t_s"]
        steady = (span - sum(walls[1:])) / (len(cases) - 1)
        print(f"{'':<10}  steady state: {steady:+.3f} s per case = {100 * steady / per_case:+.1f} % "
              f"(target <= 2 %): cases 2..N, against their direct run time")
        dispatch = (span - sum(e["wall_s"] for e in log[1:])) / (len(cases) - 1)
        slower = sum(e["wall_s"] for e in log[1:]) / sum(walls[1:]) - 1  # the worker's first case has its imports
        print(f"{'':<10}  of which dispatch {dispatch:+.3f} s per case = {100 * dispatch / per_case:+.1f} % "
              f"(completion to completion minus the case's own time on the worker); cases 2..N ran "
              f"{100 * slower:+.1f} % slower on the worker than in this process")
        cpu_slower = sum(e["cpu_s"] for e in log[1:]) / sum(cpus[1:]) - 1
        print(f"{'':<10}  CPU: cases 2..N took {100 * cpu_slower:+.1f} % more CPU (the worker process's, all its "
              f"threads) than in this process; load average {os.getloadavg()[0]:.1f}")
    if "dask:1" in executors:
        interleaved(tasks, cases)
        print(f"load average {os.getloadavg()[0]:.1f} at the end")


def interleaved(tasks: list, cases: list) -> None:
    """The same cases on a local pool's worker and a Dask worker, one after the other, alternating, so
    that both see the same load: what the Dask worker itself costs a case (issue 29.3: at most 2 %)."""
    import statistics
    from concurrent.futures import ProcessPoolExecutor

    from uvcosim.study import campaign_run
    pool = ProcessPoolExecutor(1)
    dask = campaign_run.DaskExecutor(None, 1)
    runs = {"local": lambda t: pool.submit(campaign_run.run_case, t).result(),
            "dask": lambda t: dask.client.submit(campaign_run.run_case, t, pure=False).result()}
    replies = {name: [] for name in runs}
    try:
        for i, case in enumerate(cases):
            for name, run in runs.items():
                reply = run(tasks[case.key])
                if i:  # the first case of each worker: its imports and first loads
                    replies[name].append(reply)
    finally:
        dask.close()
        pool.shutdown()
    for which in ("wall_s", "cpu_s"):
        ratio = statistics.median(d[which] / loc[which] for d, loc in zip(replies["dask"], replies["local"]))
        print(f"interleaved  dask:1 / local:1, {which[:-2]} per case: median of {len(replies['dask'])} per-case ratios "
              f"{ratio:.3f} ({100 * (ratio - 1):+.1f} %, target <= +2 %); medians "
              f"{statistics.median(r[which] for r in replies['dask']):.3f} s against "
              f"{statistics.median(r[which] for r in replies['local']):.3f} s")


if __name__ == "__main__":
    main()
