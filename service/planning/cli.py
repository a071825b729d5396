"""``graspstrat plan`` and the planning benchmarks (``bench plan``, ``bench fingers``)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from service.errors import SceneError, ValidationError
from service.planning.sequence import RANKINGS

MAX_SCENE_BYTES = 5 * 1024 * 1024


def read_scene_file(path: str) -> Any:
    """JSON document of a scene file; :class:`SceneError` for unreadable or bad JSON."""
    p = Path(path)
    if not p.is_file():
        raise SceneError("scene", f"no such file: {path}")
    if p.stat().st_size > MAX_SCENE_BYTES:
        raise SceneError("scene", f"file larger than {MAX_SCENE_BYTES} bytes")
    try:
        return json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SceneError("scene", f"not valid JSON: {exc}") from None


def _csv(value: str | None) -> list[str] | None:
    if value is None:
        return None
    return [v.strip() for v in value.split(",") if v.strip()]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="plan grasps for a scene file (the plan of scene-format.md)")
    p.add_argument("scene", help="scene JSON file")
    p.add_argument("--order", help="comma-separated catalog types (default: the scene's order)")
    p.add_argument("--ranking", choices=RANKINGS, default="overall")
    p.add_argument("--remove", help="comma-separated object ids to plan as if gone")
    p.add_argument("--camera", choices=["sim"], help="perceive the scene through the simulated camera first")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulated camera's noise")
    p.add_argument("--no-fingers", action="store_true", help="skip the finger position planner")
    p.add_argument("--data-dir", help="data directory of the graph store (env GRASPSTRAT_DATA_DIR)")
    p.add_argument("--json", action="store_true", help="print the plan as JSON")
    p.set_defaults(handler=cmd_plan)


def register_bench(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="world model + store + sequence timings for 12..96 objects")
    p.add_argument("--repeats", type=int, default=50)
    p.add_argument("--sizes", default="24,48,96", help="generated bin sizes besides exp3-seed0")
    p.add_argument("--data-dir", help="graph store directory (default: a temporary one)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler=cmd_bench_plan)
    f = sub.add_parser("fingers", help="finger position planner timings on exp2-clutter")
    f.add_argument("--json", action="store_true")
    f.set_defaults(handler=cmd_bench_fingers)


def cmd_plan(args: argparse.Namespace) -> int:
    from service.pipeline import plan_scene_document
    from service.runtime import open_runtime

    doc = read_scene_file(args.scene)
    order = _csv(args.order)
    remove = set(_csv(args.remove) or [])
    with open_runtime(args.data_dir) as rt:
        plan = plan_scene_document(
            rt,
            doc,
            order=order,
            ranking=args.ranking,
            remove=remove,
            camera="sim" if args.camera else None,
            seed=args.seed,
            fingers=not args.no_fingers,
        )
    if args.json:
        json.dump(plan, sys.stdout, indent=2)
        print()
    else:
        print(format_plan(plan))
    return 0


def format_plan(plan: dict) -> str:
    """A readable table of a plan."""
    lines = [f"plan {plan['plan_id']}  world model {plan['world_model_id']}  scene {plan.get('scene', '')}"]
    if plan.get("perceived") is not None:
        lines.append(f"perceived {len(plan['perceived'])} objects")
    lines.append(f"{'rank':>4}  {'object':<14} {'grasp':<6} {'score':>8}  {'capab.':>6} {'vision':>6} {'mpv m':>6}  stiffness  fingers")
    for e in plan["ranked"]:
        c = e["components"]
        fp = e.get("finger_plan", {})
        fingers = fp.get("status") or "-" if fp.get("invoked") else "-"
        lines.append(
            f"{e['rank']:>4}  {e['object_id']:<14} {e['grasp_type']:<6} {e['score']:>8.3f}  "
            f"{c['capability']:>6.2f} {c['vision']:>6.2f} {c['mpv']:>6.3f}  {e['stiffness']['level']:<9}  {fingers}"
        )
    if not plan["ranked"]:
        lines.append("   (no feasible grasp)")
    if plan["rejected"]:
        lines.append("rejected:")
        for r in plan["rejected"]:
            extra = f" by {', '.join(r['blocking'])}" if r["blocking"] else ""
            lines.append(f"  {r['object_id']:<14} {r['grasp_type']:<6} {r['reason']}{extra}")
    t = plan["timing_ms"]
    lines.append("timing ms: " + "  ".join(f"{k} {v:.2f}" for k, v in t.items()))
    return "\n".join(lines)


def cmd_bench_plan(args: argparse.Namespace) -> int:
    from service.planning.bench import run_plan_benchmark

    if args.repeats < 1:
        raise ValidationError("--repeats", "must be >= 1")
    sizes = [int(s) for s in (_csv(args.sizes) or [])]
    result = run_plan_benchmark(sizes=sizes, repeats=args.repeats, data_dir=args.data_dir)
    if args.json:
        print(json.dumps(result))
    else:
        for r in result["results"]:
            print(
                f"{r['objects']:>4} objects ({r['scene']}): p50 {r['p50_ms']:.2f} ms  p95 {r['p95_ms']:.2f} ms  "
                f"pure p50 {r['pure_p50_ms']:.2f} ms  store p50 {r['store_p50_ms']:.2f} ms  grasps {r['grasps']}"
            )
    return 0


def cmd_bench_fingers(args: argparse.Namespace) -> int:
    from service.planning.fingers_bench import run_fingers_benchmark

    result = run_fingers_benchmark()
    if args.json:
        print(json.dumps(result))
    else:
        print(", ".join(f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}" for k, v in result.items()))
    return 0
