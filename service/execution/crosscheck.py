"""Two judges for one figure: every planned attempt replayed in the MuJoCo cell.

For each generated bin of a suite (:func:`service.execution.suites.suite_bin`) the
order runs in the rule-based cell as in ``evaluate``; before each attempt the true world
is copied and the same plan entry and stiffness are executed in a fresh MuJoCo
cell built from that copy (:func:`~service.execution.cell.build_mujoco_cell`). The
rule-based cell then executes it and the order goes on with its verdict. Both
outcomes are compared: delivered or not.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from hardware_adapters.sim.world import world_from_dict, world_to_dict
from service.capability import CapabilityMaps, CapabilityResolver
from service.domain.catalog import load_default_catalog
from service.domain.scene import load_scene
from service.execution.cell import build_mujoco_cell, build_sim_cell
from service.execution.orders import order_from_types
from service.execution.runner import OrderRunner
from service.pipeline import Planner
from service.execution.suites import suite_bin


@dataclass
class Pair:
    seed: int
    grasp_type: str
    sim: str
    mujoco: str
    mujoco_wall_s: float
    mujoco_cpu_s: float = 0.0
    object_id: str = ""
    stiffness: float = 0.0
    sim_detail: str = ""
    mujoco_detail: str = ""
    strip: str = ""


@dataclass
class CrossCheck:
    pairs: list[Pair] = field(default_factory=list)
    compile_ms: list[float] = field(default_factory=list)

    def summary(self) -> dict:
        n = len(self.pairs)
        m = {"sim_delivered/mujoco_delivered": 0, "sim_delivered/mujoco_failed": 0,
             "sim_failed/mujoco_delivered": 0, "sim_failed/mujoco_failed": 0}
        by_kind: dict[str, dict[str, int]] = {}
        for p in self.pairs:
            a, b = p.sim == "delivered", p.mujoco == "delivered"
            m[f"sim_{'delivered' if a else 'failed'}/mujoco_{'delivered' if b else 'failed'}"] += 1
            if a != b:
                key = f"{p.grasp_type}: sim {p.sim} / mujoco {p.mujoco}"
                by_kind.setdefault(p.grasp_type, {})[key] = by_kind.setdefault(p.grasp_type, {}).get(key, 0) + 1
        agree = m["sim_delivered/mujoco_delivered"] + m["sim_failed/mujoco_failed"]
        walls = sorted(p.mujoco_wall_s for p in self.pairs)
        cpus = sorted(p.mujoco_cpu_s for p in self.pairs)
        return {
            "attempts": n,
            "confusion": m,
            "agreement": agree / n if n else 0.0,
            "disagreements": by_kind,
            "mujoco_attempt_wall_s_p50": walls[n // 2] if n else 0.0,
            "mujoco_attempt_wall_s_p95": walls[min(n - 1, int(0.95 * n))] if n else 0.0,
            "mujoco_attempt_cpu_s_p50": cpus[n // 2] if n else 0.0,
            "mujoco_attempt_cpu_s_p95": cpus[min(n - 1, int(0.95 * n))] if n else 0.0,
            "mujoco_build_ms_p50": sorted(self.compile_ms)[len(self.compile_ms) // 2] if self.compile_ms else 0.0,
            "pairs": [asdict(p) for p in self.pairs],
        }


def crosscheck(
    seeds, *, suite: str = "exp3", n_objects: int = 12, order_size: int = 5, frames: Path | None = None,
    max_frames: int = 8,
) -> CrossCheck:
    """Run the orders of the bins of ``suite`` (:mod:`service.execution.suites`) for
    ``seeds`` in the rule-based cell, replaying each attempt in MuJoCo.

    ``frames``: a folder that receives, for the first ``max_frames`` attempts the two
    judges disagree on, the MuJoCo cell's strip of the attempt (top, side and close-up
    depth frames after every command, :mod:`~hardware_adapters.mujoco.frames`: the
    first column is the bin before the attempt, the last after it), named by seed,
    attempt, object and both verdicts; the pair records the file's name. Recording the
    strips ray-casts three views per command, so the timings of a run with ``frames``
    are not those of the cell.

    Raises:
        ValidationError: an unknown suite name.
    """

    if frames is not None:
        frames.mkdir(parents=True, exist_ok=True)
    catalog = load_default_catalog()
    planner = Planner(capability_for=CapabilityResolver(CapabilityMaps(None, progress=False)), store=None)
    result = CrossCheck()
    for seed in seeds:
        doc = suite_bin(suite, seed, catalog, n_objects=n_objects, order_size=order_size)
        scene = load_scene(doc, catalog)
        cell = build_sim_cell(scene, seed=seed)
        sim_execute = cell.execute

        def execute(entry: dict, stiffness: float, _seed=seed, _scene=scene, _cell=cell, _run=sim_execute):
            t0 = time.perf_counter()
            twin = build_mujoco_cell(_scene, seed=_seed, world=world_from_dict(world_to_dict(_cell.world)),
                                     strip=frames is not None)
            result.compile_ms.append((time.perf_counter() - t0) * 1e3)
            t0, c0 = time.perf_counter(), time.process_time()
            m = twin.execute(entry, stiffness)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            s = _run(entry, stiffness)
            name = ""
            split = (s.reason == "delivered") != (m.reason == "delivered")
            if frames is not None and split and sum(1 for p in result.pairs if p.strip) < max_frames:
                png = twin.hand.last_strip_png()
                if png is not None:
                    name = f"seed{_seed}-attempt{len(result.pairs) + 1}-{entry['object_id']}-sim-{s.reason}-mujoco-{m.reason}.png"
                    (frames / name).write_bytes(png)
            twin.close()
            result.pairs.append(Pair(_seed, entry["grasp_type"], s.reason, m.reason, wall, cpu,
                                     entry["object_id"], float(stiffness), s.detail, m.detail, name))
            return s

        cell.execute = execute  # type: ignore[method-assign]
        OrderRunner(planner, cell, lambda: catalog).run(order_from_types(list(doc["order"])))
        cell.close()
    return result
