"""The ``cascade-tune`` command line.

Each subcommand lives in its own module under :mod:`cascade_tune.commands` with two
functions, ``add_parser(subparsers)`` and ``run(args) -> int``; modules are imported lazily so
that ``cascade-tune modes`` does not pay for the simulation's imports.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ._toml import ParameterError

#: subcommand -> (module, one-line help)
COMMANDS = {
    "modes": ("modes", "element frequencies and coupled modes of each axis"),
    "tune": ("tune", "tune the cascade gains; margins, crossovers, resonance"),
    "bode": ("bode", "write Bode and compliance figures (PNG)"),
    "simulate": ("simulate", "co-simulate an experiment (drives + milling)"),
    "sweep": ("sweep", "co-simulate variants (e.g. several Kv) in parallel"),
    "optimize": ("optimize", "gains and current-setpoint filters for least process vibration"),
    "reproduce": ("reproduce", "the whole paper reproduction from the shipped data"),
}


def build_parser(argv_command: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cascade-tune",
        description="Design and simulation of cascade-controlled CNC feed drives and milling.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"cascade-tune {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_) in COMMANDS.items():
        if argv_command is not None and name != argv_command:
            sub.add_parser(name, help=help_)
            continue
        try:
            mod = importlib.import_module(f".commands.{module}", __package__)
        except ModuleNotFoundError as e:
            if e.name != f"{__package__}.commands.{module}":
                raise
            sub.add_parser(name, help=help_ + " (not available in this build)")
            continue
        p = sub.add_parser(name, help=help_, description=help_)
        mod.add_parser(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command if command in COMMANDS else None)
    args = parser.parse_args(argv)
    if getattr(args, "_run", None) is None:
        if args.command:
            parser.error(f"'{args.command}' is not available in this build")
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except ParameterError as e:
        print(f"cascade-tune: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cascade-tune: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
