"""`voliro-gcs` command line: one subcommand per module in voliro_gcs.commands.

Each command module exposes ``add_arguments(parser)`` and ``run(args) -> int`` (the exit code);
heavy imports stay inside ``run`` so that `voliro-gcs --help` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys

COMMANDS: dict[str, str] = {
    "serve": "run the ground station: MAVLink link, REST/WebSocket API, 3D view, recorder",
    "report": "print the tracking and efficiency report of a recorded flight (MCAP)",
    "openapi": "print the API's OpenAPI document (JSON) without starting the server",
    "import": "import a PX4 ULog flight log into the flight catalog, with its report",
    "campaigns": "register simulation campaigns' results in the flight catalog, list them",
}
# Commands whose module is not named after them ("import" is a Python keyword).
MODULES: dict[str, str] = {"import": "import_ulog"}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="voliro-gcs", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, help_text in COMMANDS.items():
        module_name = f"voliro_gcs.commands.{MODULES.get(name, name)}"
        if importlib.util.find_spec(module_name) is None:
            continue  # command not built yet
        module = importlib.import_module(module_name)
        module.add_arguments(sub.add_parser(name, help=help_text, description=help_text))
    args = parser.parse_args(argv)
    module = importlib.import_module(
        f"voliro_gcs.commands.{MODULES.get(args.command, args.command)}"
    )
    code: int = module.run(args)
    return code


if __name__ == "__main__":
    sys.exit(main())
