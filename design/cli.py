"""The command line: a small registry of subcommands, each a thin wrapper over the library.

Every subcommand lives in ``design/commands/<name>.py`` and provides ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``. Modules import their heavy
dependencies (pydrake, matplotlib) inside ``run`` so that ``--help`` stays fast.
Bad input raises :class:`design.errors.InputError`; it is printed as one line, exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .errors import InputError

# name -> module; the order is the order of `isola-rig --help`
COMMANDS = {
    "propose": "design.commands.propose",
    "params": "design.commands.params",
    "frc": "design.commands.frc",
    "isola": "design.commands.isola",
    "region": "design.commands.region",
    "modes": "design.commands.modes",
    "animate": "design.commands.animate",
    "sweep": "design.commands.sweep",
    "verify": "design.commands.verify",
    "tolerance": "design.commands.tolerance",
    "drift": "design.commands.drift",
    "budget": "design.commands.budget",
    "compare": "design.commands.compare",
    "fit": "design.commands.fit",
}


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit status 2."""

    def error(self, message):  # noqa: D401
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="isola-rig",
                     description="Design and verify test rigs whose frequency response has an "
                                 "inner detached curve (isola). Rig files are TOML in SI units; "
                                 "the output shows Hz, mm, g and m/s².")
    from . import __version__

    parser.add_argument("--version", action="version", version=f"isola-rig {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, modname in COMMANDS.items():
        mod = importlib.import_module(modname)  # a subcommand that fails to import is a bug
        p = sub.add_parser(name, help=mod.HELP, description=getattr(mod, "DESCRIPTION", mod.HELP),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _where(err: BaseException) -> str:
    """``module.py:line`` of the innermost frame of the package that raised ``err``."""
    import traceback
    from pathlib import Path

    package = Path(__file__).resolve().parent
    tb = traceback.extract_tb(err.__traceback__)
    frames = [f for f in tb if Path(f.filename).resolve().is_relative_to(package)]
    f = (frames or tb)[-1]
    path = Path(f.filename).resolve()
    return f"{path.relative_to(package.parent) if path.is_relative_to(package) else path.name}:{f.lineno}"


def main(argv: list[str] | None = None) -> int:
    import numpy as np

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        print(f"isola-rig: error: give a command ({', '.join(COMMANDS)}); "
              "isola-rig --help says what each does", file=sys.stderr)
        return 2
    from .commands._common import Terminated, terminate_as_interrupt

    try:
        # SIGTERM stops any command as Ctrl-C does: the files it was writing (temporary files,
        # a report's staging folder) are removed on the way out, none is left half-written
        with terminate_as_interrupt():
            return int(args._run(args) or 0)
    except InputError as err:
        print(f"isola-rig {args.command}: error: {err}", file=sys.stderr)
        return 2
    except (FloatingPointError, OverflowError, ZeroDivisionError, np.linalg.LinAlgError) as err:
        # The last resort: inputs are checked when read (design.rig, design.physics.params),
        # so this is an input at the edge of what the numerics handle. One line that says
        # where, instead of a traceback.
        print(f"isola-rig {args.command}: error: numerical failure at {_where(err)} "
              f"({type(err).__name__}: {err}); the input is at the edge of what the computation "
              "handles", file=sys.stderr)
        return 2
    except Terminated:
        print(f"isola-rig {args.command}: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print(f"isola-rig {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (`isola-rig ... | head`): stop quietly, as other tools do
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as err:
        # the last resort for a file that could not be read or written after the checks
        # (they probe every output folder before any work): one line naming the file
        where = f"{err.filename}: " if err.filename else ""
        print(f"isola-rig {args.command}: error: {where}{err.strerror or err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
