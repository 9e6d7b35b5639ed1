"""`voliro-sim` command line: one subcommand per module in voliro_sim.commands.

Each command module exposes ``add_arguments(parser)`` and ``run(args) -> int`` (the exit code);
command modules keep heavy imports inside ``run`` so that `voliro-sim --help` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys

COMMANDS: dict[str, str] = {
    "campaign": "run a campaign of headless flights over model errors, disturbances and "
                "parameters (or `campaign report DIR`)",
    "envelope": "force/torque envelopes, condition-number maps and hover efficiency",
    "fly": "fly a built-in or file trajectory headless and print tracking/efficiency metrics",
    "run": "run the simulated vehicle with its PX4-like MAVLink endpoint",
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="voliro-sim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, help_text in COMMANDS.items():
        if importlib.util.find_spec(f"voliro_sim.commands.{name}") is None:
            continue  # command not built yet
        module = importlib.import_module(f"voliro_sim.commands.{name}")
        module.add_arguments(sub.add_parser(name, help=help_text, description=help_text))
    args = parser.parse_args(argv)
    module = importlib.import_module(f"voliro_sim.commands.{args.command}")
    code: int = module.run(args)
    return code


if __name__ == "__main__":
    sys.exit(main())
