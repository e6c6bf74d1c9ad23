"""Command-line interface: ``python -m biped <command>`` or ``biped <command>``.

Each command is a function ``add_<name>(subparsers)`` that registers its
sub-parser and sets ``func`` to the handler; :data:`COMMANDS` lists them.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Callable, Sequence

__all__ = ["main", "build_parser", "COMMANDS"]


def _info(args: argparse.Namespace) -> int:
    from .dynamics import Model
    from .kinematics import JOINTS
    from .params import PARAM_NAMES

    model = Model(passive=args.passive)
    out = {
        "params": dict(zip(PARAM_NAMES, model.p.tolist())),
        "ratio": model.params.ratio,
        "leg_length": model.params.leg_length,
        "total_mass": model.params.total_mass,
        "passive": None if model.passive is None else JOINTS[model.passive],
    }
    print(json.dumps(out, indent=None if args.json else 2))
    return 0


def add_info(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="print the model's parameters")
    p.add_argument("--passive", default="stance_hip", help="passive joint name (default: stance_hip)")
    p.add_argument("--json", action="store_true", help="one-line JSON")
    p.set_defaults(func=_info)


#: Registration functions of the sub-commands.
COMMANDS: list[Callable[[argparse._SubParsersAction], None]] = [add_info]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered command."""
    parser = argparse.ArgumentParser(prog="biped", description="Co-design of a planar 5-link biped walker.")
    sub = parser.add_subparsers(dest="command", required=True)
    for add in COMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ValueError as exc:  # bad input: a clear message, not a traceback
        print(f"biped: error: {exc}", file=sys.stderr)
        return 2
