"""``graspstrat crosscheck``: every planned attempt judged by the rule-based and the MuJoCo cell
(:mod:`service.execution.crosscheck`)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from service.errors import ValidationError
from service.execution.crosscheck import crosscheck
from service.execution.evaluate import SUITES


def register(sub: argparse._SubParsersAction) -> None:
    x = sub.add_parser("crosscheck", help="replay every planned attempt in the rule-based and the MuJoCo cell")
    x.add_argument("--suite", choices=SUITES, default="exp3", help="scene suite (exp3: Experiment III's bin generator)")
    x.add_argument("--scenes", type=int, default=10)
    x.add_argument("--seed", type=int, default=0, help="first scene seed")
    x.add_argument("--frames", metavar="DIR", help="write the MuJoCo strip (top, side and close-up views, before to after) "
                   "of the first disagreements into DIR; the timings of such a run include the drawing")
    x.add_argument("--max-frames", type=int, default=8, help="how many strips --frames writes (default 8)")
    x.add_argument("--json", action="store_true")
    x.set_defaults(handler=cmd_crosscheck)


def cmd_crosscheck(args: argparse.Namespace) -> int:
    if args.scenes < 1:
        raise ValidationError("--scenes", "must be >= 1")
    if args.max_frames < 0:
        raise ValidationError("--max-frames", "must be >= 0")
    frames = Path(args.frames) if args.frames else None
    s = crosscheck(range(args.seed, args.seed + args.scenes), suite=args.suite, frames=frames,
                   max_frames=args.max_frames).summary()
    m = s["confusion"]
    if args.json:  # stdout holds the JSON document alone
        print(json.dumps(s))
        return 0
    print(f"{s['attempts']} attempts on {args.scenes} bins; agreement {100 * s['agreement']:.1f} %")
    print("                    mujoco delivered  mujoco failed")
    print(f"sim delivered       {m['sim_delivered/mujoco_delivered']:>16}  {m['sim_delivered/mujoco_failed']:>13}")
    print(f"sim failed          {m['sim_failed/mujoco_delivered']:>16}  {m['sim_failed/mujoco_failed']:>13}")
    for kind, rows in sorted(s["disagreements"].items()):
        for key, n in sorted(rows.items(), key=lambda kv: -kv[1]):
            print(f"  {key}: {n}")
    split = [p for p in s["pairs"] if (p["sim"] == "delivered") != (p["mujoco"] == "delivered")]
    for p in split[:20]:
        print(f"  seed {p['seed']} {p['object_id']} {p['grasp_type']} at stiffness {p['stiffness']:.2f}: "
              f"sim {p['sim']} ({p['sim_detail']}) / mujoco {p['mujoco']} ({p['mujoco_detail']})"
              + (f" [{p['strip']}]" if p["strip"] else ""))
    print(f"mujoco attempt wall p50 {s['mujoco_attempt_wall_s_p50']:.2f} s, p95 {s['mujoco_attempt_wall_s_p95']:.2f} s; "
          f"build p50 {s['mujoco_build_ms_p50']:.1f} ms")
    return 0
