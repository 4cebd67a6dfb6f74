"""The ``uvcosim`` command line.

Each sub-command lives in the module that owns the work; this file only dispatches, so that
``uvcosim --help`` stays fast (heavy imports happen inside the chosen sub-command).

    uvcosim build-fmu [--fmi-version {2,3}]      fmu_plant.build
    uvcosim run SYSTEM.toml [...]                 cosim.run_cli
    uvcosim inspect FMU|SYSTEM                    cosim.run_cli
    uvcosim reproduce [...]                       cosim.reproduce

Exit codes: 0 success, 1 the run failed, 2 usage error, 64 a bad system file or value.
"""
from __future__ import annotations

import importlib
import sys

COMMANDS = {
    "build-fmu": ("fmu_plant.build", "main", "build the RexROV plant FMU from its C sources"),
    "run": ("cosim.run_cli", "run_main", "run a system file (TOML) on a fixed communication step"),
    "inspect": ("cosim.run_cli", "inspect_main", "list the variables of an FMU or the slaves and connections of a system"),
    "reproduce": ("cosim.reproduce", "main", "run the paper's six co-simulations and write metrics, tables and figures"),
}

USAGE = "usage: uvcosim [-h] [--version] {" + ",".join(COMMANDS) + "} ..."


def _help() -> str:
    lines = [USAGE, "", "Co-simulation of underwater-vehicle region tracking control (plant FMU + Python slaves).", "",
             "commands:"]
    for name, (_, _, text) in COMMANDS.items():
        lines.append(f"  {name:<12} {text}")
    lines += ["", "Run 'uvcosim COMMAND --help' for the options of a command."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_help())
        return 0 if argv else 2
    if argv[0] == "--version":
        from cosim import __version__
        print(f"uvcosim {__version__}")
        return 0
    command, rest = argv[0], argv[1:]
    if command not in COMMANDS:
        print(f"{USAGE}\nuvcosim: error: unknown command {command!r} (choose from {', '.join(COMMANDS)})",
              file=sys.stderr)
        return 2
    module, func, _ = COMMANDS[command]
    return int(getattr(importlib.import_module(module), func)(rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
