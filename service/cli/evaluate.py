"""``graspstrat evaluate``: an Experiment-III campaign on generated bins, on local processes or Ray.

The episodes of every configuration run on one engine (:mod:`service.execution.engines`),
each logged to ``OUT/episodes.jsonl`` as it finishes; ``--resume`` skips the episodes
already there. Result files: :mod:`service.execution.evaluate`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from pathlib import Path

from service.cli.common import add_camera_flag, settings_from_args
from service.errors import ValidationError
from service.execution.engines import ENGINES, make_engine
from service.execution.evaluate import (
    ABLATIONS,
    CELLS,
    SUITES,
    EpisodeConfig,
    aggregate,
    bar_chart,
    campaign_keys,
    run_campaign,
    write_results,
)
from service.domain.plan import DEFAULT_RANKING
from service.planning.sequence import RANKINGS

SUMMARY_KEYS = ("suite", "success_rate", "orders_completed", "attempts_per_item", "attempts_per_delivered_item", "actions",
                "failures_by_reason", "delivered_by_type", "damaged", "items_ordered", "items_delivered",
                "episodes", "cycle_time_s_per_item", "planning_ms_per_iteration", "planning_ms_p50", "planning_ms_max",
                "compute_s_per_episode_p50")
#: The fields of each configuration under ``compare`` in the JSON summary.
COMPARE_KEYS = ("success_rate", "orders_completed", "attempts_per_item", "attempts_per_delivered_item", "actions", "damaged",
                "failures_by_reason", "delivered_by_type")


def register(sub: argparse._SubParsersAction) -> None:
    e = sub.add_parser("evaluate", help="Experiment III on generated bins, with ablations, on local processes or Ray")
    e.add_argument("--scenes", type=int, default=20)
    e.add_argument("--seed", type=int, default=0, help="first scene seed")
    e.add_argument("--objects", type=int, default=EpisodeConfig.n_objects, help=f"objects per bin (default {EpisodeConfig.n_objects})")
    e.add_argument("--order-size", type=int, default=EpisodeConfig.order_size,
                   help=f"items per order (default {EpisodeConfig.order_size})")
    e.add_argument("--suite", default="exp3", help=f"scene suite ({', '.join(SUITES)}; default exp3)")
    e.add_argument("--cell", default="sim", help=f"cell the episodes run on ({', '.join(CELLS)}; default sim)")
    e.add_argument("--ranking", choices=RANKINGS, default=DEFAULT_RANKING)
    e.add_argument("--stiffness", choices=["planned", "low", "medium", "high"], default="planned")
    e.add_argument("--no-finger-planner", action="store_true")
    e.add_argument("--compare", action="store_true", help="run every ablation side by side and draw a bar chart")
    e.add_argument("--engine", choices=ENGINES, default="local", help="local processes (default) or Ray tasks")
    e.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="local processes; with --engine ray and no --address, the CPUs of the private Ray instance")
    e.add_argument("--address", help="Ray cluster to join: auto, or ray://host:port (default: a private local instance)")
    e.add_argument("--cpus-per-task", type=float, default=1.0, help="Ray: num_cpus of each episode task (default 1)")
    e.add_argument("--max-in-flight", type=int, help="Ray: tasks submitted at once (default 2 x the tasks the CPUs run)")
    e.add_argument("--max-retries", type=int, default=3, help="Ray: resubmissions of a task whose worker died (default 3)")
    e.add_argument("--runtime-env", help='Ray: runtime environment as JSON, e.g. \'{"working_dir": ".", "pip": ["numpy"]}\'')
    e.add_argument("--resume", action="store_true", help="skip the episodes already logged in --out")
    e.add_argument("--out", default="evaluation", help="folder for the episode log and the CSV, JSON and PNG results")
    e.add_argument("--json", action="store_true")
    add_camera_flag(e)
    e.set_defaults(handler=cmd_evaluate)


def _runtime_env(text: str | None) -> dict | None:
    if text is None:
        return None
    try:
        env = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValidationError("--runtime-env", f"not valid JSON: {exc}") from None
    if not isinstance(env, dict):
        raise ValidationError("--runtime-env", "must be a JSON object")
    return env


def cmd_evaluate(args: argparse.Namespace) -> int:
    if args.scenes < 1:
        raise ValidationError("--scenes", "must be >= 1")
    if args.workers < 1:
        raise ValidationError("--workers", "must be >= 1")
    if args.objects < 1:
        raise ValidationError("--objects", "must be >= 1")
    if not 1 <= args.order_size <= args.objects:
        raise ValidationError("--order-size", "must be between 1 and --objects")
    if args.engine != "ray":
        given = [f for f in ("address", "runtime_env", "max_in_flight") if getattr(args, f) is not None]
        if given:
            raise ValidationError("--" + given[0].replace("_", "-"), "needs --engine ray")
    settings = settings_from_args(args, ("sim_camera",))
    seeds = range(args.seed, args.seed + args.scenes)
    size = {"n_objects": args.objects, "order_size": args.order_size, "camera": settings.sim_camera}
    configs = [dataclasses.replace(c, **size) for c in ABLATIONS] if args.compare else [
        EpisodeConfig(ranking=args.ranking, stiffness=args.stiffness, finger_planner=not args.no_finger_planner, **size)
    ]
    keys = campaign_keys(seeds, configs, suite=args.suite, cell=args.cell)
    runtime_env = _runtime_env(args.runtime_env)
    # Workers of a remote cluster cannot see this machine's folders: they keep maps in memory.
    cache_dir = None if args.address else settings.capability_cache_dir()
    out = Path(args.out)
    engine = make_engine(
        args.engine, workers=args.workers, address=args.address, cpus_per_task=args.cpus_per_task,
        max_in_flight=args.max_in_flight, max_retries=args.max_retries, runtime_env=runtime_env,
    )
    try:
        campaign = run_campaign(keys, engine, out, resume=args.resume, progress=sys.stderr.isatty() or not args.json,
                                cache_dir=cache_dir)
    finally:
        engine.close()
    # with --json, stdout holds the JSON document alone; the lines for people go to stderr
    say = sys.stderr if args.json else sys.stdout
    if args.resume:
        print(f"resumed {campaign.resumed} logged episodes, ran {campaign.ran}", file=say)
    by_config = {c.label: [r for r in campaign.records if r["config"] == c.label] for c in configs}
    results = [aggregate(by_config[c.label], c) for c in configs]
    for r in results:
        print(
            f"{args.suite}: {r['config']:<32} delivered {r['items_delivered']}/{r['items_ordered']} "
            f"({100 * r['success_rate']:.1f} %)  orders completed {r['orders_completed']}/{r['episodes']}  "
            f"attempts/delivered item {r['attempts_per_delivered_item']:.2f} (actions {r['actions']})  "
            f"damaged {r['damaged']}  cycle {r['cycle_time_s_per_item']:.1f} s/item  "
            f"plan p50 {r['planning_ms_p50']:.1f} ms/iter (mean {r['planning_ms_per_iteration']:.1f}, max {r['planning_ms_max']:.1f})  compute p50 {r['compute_s_per_episode_p50']:.2f} s/episode",
            file=say,
        )
    paths = write_results(results, out)
    if args.compare:
        paths["chart"] = bar_chart(results, out / "evaluation.png")
    print("wrote " + ", ".join(paths.values()), file=say)
    if args.json:
        summary = {k: results[0][k] for k in SUMMARY_KEYS}
        if args.compare:
            summary["compare"] = {r["config"]: {k: r[k] for k in COMPARE_KEYS} for r in results}
        summary["engine"] = engine.name
        summary["resumed"], summary["ran"] = campaign.resumed, campaign.ran
        summary["files"] = paths
        print(json.dumps(summary))
    return 0
