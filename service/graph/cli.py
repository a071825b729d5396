"""Command line of the graph store: ``graspstrat bench store``."""

from __future__ import annotations

import argparse
import json

from service.graph.bench import bench_store


def register_bench(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "store",
        help="time save_world_model + grasp_nodes on a temporary graph store",
        description="p50/p95 (ms) of writing a world model and reading its grasp nodes back, "
        "on a store already holding `retention` snapshots (retention deletes included).",
    )
    p.add_argument("--objects", type=int, nargs="+", default=[12], help="objects per world model")
    p.add_argument("--runs", type=int, default=200)
    p.add_argument("--retention", type=int, default=200)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=_bench)


def _bench(args: argparse.Namespace) -> int:
    out = bench_store(tuple(args.objects), runs=args.runs, retention=args.retention)
    if args.json:
        print(json.dumps(out))
    else:
        for r in out["results"]:
            print(
                f"{r['objects']:4d} objects: save p50 {r['save_p50_ms']:.2f} ms (p95 {r['save_p95_ms']:.2f}), "
                f"grasp_nodes p50 {r['read_p50_ms']:.2f} ms (p95 {r['read_p95_ms']:.2f}), "
                f"total p50 {r['total_p50_ms']:.2f} ms (p95 {r['total_p95_ms']:.2f})"
            )
    return 0
