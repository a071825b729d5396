"""The ``graspstrat`` command line.

Each feature package contributes its commands through a ``cli`` module with
``register(subparsers)`` (top-level commands) and/or ``register_bench(subparsers)``
(``graspstrat bench ...``). A handler returns the process exit code.
Exit codes: 0 success, 1 failure, 2 bad input (the message names the field).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from service.errors import GraspstratError, ValidationError

#: Modules that contribute commands, in help order.
COMMAND_MODULES = (
    "service.capability.cli",
    "service.planning.cli",
    "service.perception.cli",
    "service.graph.cli",
    "service.execution.cli",
    "service.api.cli",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="graspstrat", description="Grasp strategy planning for picking from cluttered bins with a variable-stiffness hand.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    bench = sub.add_parser("bench", help="benchmarks that print figures")
    bench_sub = bench.add_subparsers(dest="bench", metavar="BENCH")
    bench.set_defaults(handler=lambda args: (bench.print_help(), 2)[1])
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        if hasattr(module, "register"):
            module.register(sub)
        if hasattr(module, "register_bench"):
            module.register_bench(bench_sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 2
    try:
        return int(handler(args) or 0)
    except ValidationError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except GraspstratError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
