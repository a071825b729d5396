"""``graspstrat demo``: one order end-to-end in simulation."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from importlib import resources
from pathlib import Path

from service.bootstrap import open_runtime
from service.cli.common import add_camera_flag, read_scene_file, settings_with
from service.execution.cell import CELLS
from service.execution.demo import run_scene_order

SCENARIOS = {"exp1-edge": "exp1-edge", "exp1-top": "exp1-top", "exp1-wall": "exp1-wall",
             "exp2-uncertainty": "exp2-uncertainty", "exp2-clutter": "exp2-clutter", "exp3": "exp3-seed0"}


def register(sub: argparse._SubParsersAction) -> None:
    d = sub.add_parser("demo", help="one order end-to-end in the simulated cell")
    g = d.add_mutually_exclusive_group()
    g.add_argument("--scenario", choices=sorted(SCENARIOS), default="exp3")
    g.add_argument("--scene", help="a scene file (its order is the order)")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--data-dir", help="graph store directory (env GRASPSTRAT_DATA_DIR)")
    d.add_argument("--cell", choices=CELLS, default="sim", help="rule-based (sim) or physics (mujoco) cell")
    d.add_argument("--frames", metavar="DIR", help="write PNG strips of each attempt's depth frames (--cell mujoco)")
    d.add_argument("--json", action="store_true", help="last line: a JSON summary")
    add_camera_flag(d)
    d.set_defaults(handler=cmd_demo)


def _scene_doc(args: argparse.Namespace) -> dict:
    if args.scene:
        return read_scene_file(args.scene)
    text = resources.files("service.data").joinpath(f"scenarios/{SCENARIOS[args.scenario]}.json").read_text()
    return json.loads(text)


def run_demo(
    doc: dict,
    *,
    seed: int = 0,
    data_dir: str | Path | None = None,
    log: Callable[[str], None] = print,
    camera: str | None = None,
    cell: str = "sim",
    frames: str | None = None,
) -> dict:
    """Run the scene's ``order`` on a simulated cell (``cell``: ``sim`` or ``mujoco``)
    whose ground truth is the scene, recorded in the graph store of the settings
    (``data_dir`` overrides ``GRASPSTRAT_DATA_DIR``, ``camera`` the camera model
    ``GRASPSTRAT_SIM_CAMERA``); returns the summary of
    :func:`service.execution.demo.run_scene_order`. ``frames``: a folder for PNG strips
    of the depth frames of every attempt (MuJoCo cell only)."""
    settings = settings_with(data_dir=data_dir, sim_camera=camera)
    with open_runtime(settings) as rt:
        return run_scene_order(rt.planner, rt.store, rt.catalog, doc, seed=seed, log=log,
                               camera_model=settings.sim_camera, cell=cell, frames=frames)


def cmd_demo(args: argparse.Namespace) -> int:
    doc = _scene_doc(args)
    # with --json, stdout holds the JSON document alone; the order's narration goes to stderr
    say = (lambda line: print(line, file=sys.stderr)) if args.json else print
    summary = run_demo(doc, seed=args.seed, data_dir=args.data_dir, log=say, camera=args.sim_camera,
                       cell=args.cell, frames=args.frames)
    if args.json:
        print(json.dumps(summary))
    return 0 if not summary["failed"] and not summary["damaged"] else 1

