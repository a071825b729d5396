"""``graspstrat bench ...``: the benchmarks of :mod:`service.bench`, one subcommand each.

``capability`` (:mod:`service.bench.capability`), ``plan`` (:mod:`service.bench.plan`),
``fingers`` (:mod:`service.bench.fingers`), ``perception``
(:mod:`service.bench.perception`), ``store`` (:mod:`service.bench.store`), ``load``
(:mod:`service.bench.load`) and ``evaluate-engines`` (:mod:`service.bench.engines`). Each prints its figures, or one JSON object with ``--json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path

from service.bench.capability import run_bench
from service.bench.engines import run_engines_benchmark
from service.bench.fingers import run_fingers_benchmark
from service.bench.perception import SUITES, bin_fill_figures, run_benchmark, write_figures
from service.bench.plan import run_plan_benchmark
from service.bench.store import bench_store, bench_store_batches
from service.cli.common import add_camera_flag, camera_from_args, csv_list, print_figures, print_table
from service.errors import ValidationError


def _bench(
    bench_sub: argparse._SubParsersAction, name: str, handler: object, help: str, description: str | None = None,
    json_help: str = "print one JSON object",
) -> argparse.ArgumentParser:
    """The parser of ``graspstrat bench <name>``, with its handler and the ``--json`` flag every bench has."""
    parser = bench_sub.add_parser(name, help=help, description=description)
    parser.add_argument("--json", action="store_true", help=json_help)
    parser.set_defaults(handler=handler)
    return parser


def register(sub: argparse._SubParsersAction) -> None:
    bench = sub.add_parser("bench", help="benchmarks that print figures")
    bench_sub = bench.add_subparsers(dest="bench", metavar="BENCH")
    bench.set_defaults(handler=lambda args: (bench.print_help(), 2)[1])

    b = _bench(bench_sub, "capability", cmd_capability, "capability map: build time and queries per second")
    b.add_argument("--queries", type=int, default=1_000_000, help="queries per timing run")
    b.add_argument("--repeats", type=int, default=3)
    b.add_argument("--no-build", action="store_true", help="time queries on the default map only")
    b.add_argument("--workers", type=int, default=None)

    p = _bench(bench_sub, "plan", cmd_plan, "world model + store + sequence timings for 12..96 objects")
    p.add_argument("--repeats", type=int, default=50)
    p.add_argument("--sizes", default="24,48,96", help="generated bin sizes besides exp3-seed0")
    p.add_argument("--data-dir", help="graph store directory (default: a temporary one)")

    _bench(bench_sub, "fingers", cmd_fingers, "finger position planner timings on exp2-clutter")

    r = _bench(bench_sub, "perception", cmd_perception, "perception speed and accuracy on generated bins")
    r.add_argument("--scenes", type=int, default=100, help="generated bins per suite (default 100)")
    r.add_argument("--suite", action="append", metavar="NAME", help="a suite to run: exp3 or groceries (repeatable; default: all)")
    r.add_argument("--figures", type=Path, default=None, help="also write the depth and segmentation PNGs here")
    add_camera_flag(r)
    r.add_argument("--seed", type=int, default=1000, help="seed of the first bin")
    r.add_argument("--objects", type=int, default=12, help="objects per bin (default 12)")
    r.add_argument("--coverage", type=float, nargs=2, default=(0.55, 0.60), metavar=("LOW", "HIGH"), help="floor share the footprints cover (default 0.55 0.60)")

    s = _bench(
        bench_sub, "store", cmd_store, "time save_world_model + grasp_nodes on a temporary graph store",
        "p50/p95 (ms) of writing a world model and reading its grasp nodes back, "
        "on a store already holding `retention` snapshots (retention deletes included).",
    )
    s.add_argument("--objects", type=int, nargs="+", default=[12], help="objects per world model")
    s.add_argument("--runs", type=int, default=200)
    s.add_argument("--retention", type=int, default=200)
    s.add_argument("--batches", type=int, nargs="+", default=None, metavar="N",
                   help="time instead the writer thread: exp3-seed0 world models stored N per transaction")
    s.add_argument("--stored", type=int, nargs="+", default=[0, 500, 2000],
                   help="with --batches: snapshots stored before timing (default 0 500 2000)")

    lo = _bench(bench_sub, "load", cmd_load, "load test of the HTTP service on a private loopback server",
                json_help="print one JSON object as the last line")
    lo.add_argument("--clients", type=int, default=8, help="concurrent clients (1..64, default 8)")
    lo.add_argument("--duration", type=float, default=10.0, help="seconds of load (1..120, default 10)")
    lo.add_argument("--malformed", type=float, default=0.1, help="share of malformed requests (0..0.5, default 0.1)")
    lo.add_argument("--targets", action="store_true",
                    help="plan throughput with 1 and --clients clients, and health latency during a 5 s operator query")

    ee = _bench(
        bench_sub, "evaluate-engines", cmd_evaluate_engines,
        "evaluation episodes on Ray against local processes, at 1 and 2 CPUs",
        "Wall time and episodes per second of --engine ray (a private local Ray instance) and "
        "--engine local on the same episodes, interleaved in rounds; needs the ray extra.",
    )
    ee.add_argument("--episodes", type=int, default=40, help="episodes per engine and CPU count (default 40)")
    ee.add_argument("--cpus", default="1,2", help="CPU counts (default 1,2)")
    ee.add_argument("--rounds", type=int, default=4, help="chunks the engines take turns on (default 4)")
    ee.add_argument("--seed", type=int, default=0, help="first scene seed")


def _print_results(out: dict, as_json: bool, headers: list[str], row: Callable[[dict], list]) -> None:
    """``out`` as one JSON object (``as_json``), else a table with a ``row(r)`` for each of ``out["results"]``."""
    if as_json:
        print(json.dumps(out))
        return
    print_table(headers, [row(r) for r in out["results"]])


def cmd_capability(args: argparse.Namespace) -> int:
    if args.queries < 1 or args.repeats < 1:
        print("error: --queries and --repeats must be >= 1", file=sys.stderr)
        return 2
    out = run_bench(queries=args.queries, repeats=args.repeats, build=not args.no_build, workers=args.workers)
    print_figures(out, args.json)
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    if args.repeats < 1:
        raise ValidationError("--repeats", "must be >= 1")
    sizes = [int(s) for s in (csv_list(args.sizes) or [])]
    result = run_plan_benchmark(sizes=sizes, repeats=args.repeats, data_dir=args.data_dir)
    _print_results(
        result, args.json, ["objects", "scene", "p50 ms", "p95 ms", "pure p50 ms", "store p50 ms", "grasps"],
        lambda r: [r["objects"], r["scene"], r["p50_ms"], r["p95_ms"], r["pure_p50_ms"], r["store_p50_ms"], r["grasps"]],
    )
    return 0


def cmd_fingers(args: argparse.Namespace) -> int:
    result = run_fingers_benchmark()
    if args.json:
        print(json.dumps(result))
    else:
        print(f"finger planner on {result['scene']} ({result['image'][0]}x{result['image'][1]}, "
              f"{result['repeats']} repeats, noise {'on' if result['noise'] else 'off'})")
        phases = [("full bin", result)] + ([("after picks", result["after_picks"])] if "after_picks" in result else [])
        print_table(
            ["bin", "objects", "calls", "p50 ms", "p95 ms", "worst ms", "fallback worst ms", "statuses"],
            [[name, r["objects"], r["calls"], r["p50_ms"], r["p95_ms"], r["worst_ms"], r["fallback_worst_ms"], r["statuses"]]
             for name, r in phases],
        )
        print()
        print_table(
            ["object", "status", "rotation deg", "opening deg", "median ms"],
            [[o["id"], o["status"], o["rotation_deg"], o["opening_deg"], o["median_ms"]] for o in result["per_object"]],
        )
    return 0


def cmd_perception(args: argparse.Namespace) -> int:
    if not 1 <= args.scenes <= 1000:
        raise ValidationError("--scenes", "must be in [1, 1000]")
    if args.seed < 0:
        raise ValidationError("--seed", "must be >= 0")
    camera = camera_from_args(args)
    suites = tuple(args.suite) if args.suite else tuple(SUITES)
    for name in suites:
        if name not in SUITES:
            raise ValidationError("--suite", f"unknown suite {name!r}; known: {', '.join(SUITES)}")
    result = run_benchmark(args.scenes, seed=args.seed, camera=camera, suites=suites, n_objects=args.objects,
                           coverage=tuple(args.coverage))
    result["bin_fill"] = bin_fill_figures(camera=camera)
    if args.figures is not None:
        result["figures"] = write_figures(args.figures, scene_seed=args.seed, camera=camera)
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"camera model: {result['camera']['name']}, 640x480")
    for name, why in result["missing_suites"].items():
        print(f"suite {name}: not run ({why})")
    for name, r in result["suites"].items():
        print(f"suite {name}: {r['scenes']} bins of {r['objects_per_bin']} objects ({r['objects_eligible']} with half their top visible)")
        print(f"  render      p50 {r['render_ms']['p50']:.1f} ms  p95 {r['render_ms']['p95']:.1f} ms")
        print(f"  perception  p50 {r['perception_ms']['p50']:.1f} ms  p95 {r['perception_ms']['p95']:.1f} ms  "
              f"(cpu p50 {r['perception_cpu_ms']['p50']:.1f} ms; target <= 100)")
        pe = r["position_error_mm"]
        print(f"  position error median {pe['median']} mm  p95 {pe['p95']} mm  (targets <= 5, <= 15)")
        print(f"  yaw error median {r['yaw_error_deg']['median']} deg  p95 {r['yaw_error_deg']['p95']} deg")
        print(f"  classification {r['classification']:.3f} (target >= 0.95)  recall {r['recall']:.3f} (target >= 0.97)"
              f"  precision {r['precision']:.3f}")
        c = r["score_at_least_0.8"]
        print(f"  score >= 0.8: {c['objects']} objects, {c['correct']:.3f} correct (target >= 0.99)")
        for t, row in r["confusion"].items():
            print(f"    {t:10s} " + ", ".join(f"{p} {n}" for p, n in row.items()))
    print("  bin fill: " + ", ".join(f"{k} {v:.3f}" for k, v in result["bin_fill"].items()))
    for k, v in result.get("figures", {}).items():
        print(f"  wrote {v}")
    return 0


def cmd_store(args: argparse.Namespace) -> int:
    if args.batches:
        if min(args.batches) < 1 or min(args.stored) < 0 or args.runs < 1:
            print("error: --batches and --runs must be >= 1, --stored >= 0", file=sys.stderr)
            return 2
        out = bench_store_batches(tuple(args.batches), stored=tuple(args.stored), runs=args.runs)
        _print_results(out, args.json, ["stored", "batch", "runs", "wall ms/snapshot", "CPU ms/snapshot"],
                       lambda r: [r["stored"], r["batch"], r["runs"], r["wall_ms"], r["cpu_ms"]])
        if not args.json:
            print("load average", *out["load_average"])
        return 0
    out = bench_store(tuple(args.objects), runs=args.runs, retention=args.retention)
    _print_results(
        out, args.json,
        ["objects", "save p50 ms", "save p95 ms", "grasp_nodes p50 ms", "grasp_nodes p95 ms", "total p50 ms", "total p95 ms"],
        lambda r: [r["objects"], r["save_p50_ms"], r["save_p95_ms"], r["read_p50_ms"], r["read_p95_ms"], r["total_p50_ms"],
                   r["total_p95_ms"]],
    )
    return 0


def cmd_load(args: argparse.Namespace) -> int:
    from service.bench.load import run_load_bench, run_targets  # start-up time: httpx loads only here (see cli/serve.py)

    if args.targets:
        return run_targets(clients=args.clients, duration=args.duration, as_json=args.json)
    return run_load_bench(clients=args.clients, duration=args.duration, as_json=args.json, malformed_share=args.malformed)


def cmd_evaluate_engines(args: argparse.Namespace) -> int:
    cpus = tuple(int(c) for c in (csv_list(args.cpus) or []))
    if not cpus or min(cpus) < 1:
        raise ValidationError("--cpus", "must be CPU counts >= 1")
    if args.episodes < 1 or not 1 <= args.rounds <= args.episodes:
        raise ValidationError("--rounds", "--episodes must be >= 1 and --rounds in [1, episodes]")
    out = run_engines_benchmark(args.episodes, cpus=cpus, rounds=args.rounds, seed=args.seed)
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{out['episodes']} episodes ({out['config']}), {out['rounds']} rounds; Ray start {out['ray_start_s']} s, "
          f"no-op task {out['task_overhead_ms']} ms; identical rows: {out['identical']}; load {out['load']}")
    print_table(
        ["CPUs", "local s", "local ep/s", "ray s", "ray ep/s", "ray/local", "overhead ms/episode"],
        [[c, r["local_wall_s"], r["local_episodes_per_s"], r["ray_wall_s"], r["ray_episodes_per_s"], r["ray_to_local"],
          r["overhead_ms_per_episode"]] for c, r in out["cpus"].items()],
    )
    return 0 if out["identical"] else 1
