"""Experiment III in simulation: many generated bins, full orders, the ablations.

An episode is a pure function of its :class:`EpisodeKey` (scene seed, suite,
configuration, cell): :func:`run_episode`. The bin is generated from the seed by the
suite (:mod:`service.execution.suites`: ``exp3``, 12 objects covering 55-60 % of the
floor; ``groceries``, 12 fruit and vegetables packed together; five items ordered),
the simulated cell's randomness is seeded from it, the planner runs without a store.
Every engine of :mod:`service.execution.engines` (local processes, Ray tasks) calls
that one function, so the same seeds give the same episodes on a laptop or a cluster.

A campaign (:func:`run_campaign`) appends each finished episode to
``episodes.jsonl`` in its output folder as it arrives (one fsync'd line each), so a
stopped campaign resumes where it stopped (``resume=True``) and loses at most the
episodes that were in flight. The result files (:func:`write_results`):

- ``episodes.csv``: the canonical per-episode rows, sorted by (suite, cell,
  configuration, seed), with no wall-clock field: the same seeds give a
  byte-identical file whatever the engine or the number of workers;
- ``episode_timings.csv``: the wall-clock fields of each episode (compute time,
  planning time per iteration), which vary from run to run;
- ``evaluation.csv`` / ``evaluation.json``: one summary per configuration (timings
  included).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
import statistics
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path

from tqdm import tqdm

from service.capability import CapabilityMaps, CapabilityResolver
from service.domain.catalog import load_default_catalog
from service.domain.plan import DEFAULT_RANKING
from service.domain.scene import load_scene
from service.errors import ValidationError
from service.execution.cell import CELLS as SCENE_CELLS, build_scene_cell
from service.execution.engines import Engine
from service.execution.orders import order_from_types
from service.execution.runner import NullRecorder, OrderRunner, RunnerConfig
from service.execution.suites import SUITE_NAMES, suite_bin
from service.pipeline import Planner
from service.planning.config import DEFAULT_CONFIG, PlannerConfig
from service.planning.sequence import Ranking

#: Scene suites an episode can draw its bin from (the registry of :mod:`service.execution.suites`).
SUITES: tuple[str, ...] = SUITE_NAMES
#: Cells an episode can run on (:func:`service.execution.cell.build_scene_cell`).
CELLS: tuple[str, ...] = SCENE_CELLS
#: The episode log of a campaign's output folder.
LOG_NAME = "episodes.jsonl"
#: Columns of the canonical ``episodes.csv`` (no wall-clock field).
EPISODE_FIELDS = ("suite", "cell", "config", "seed", "ordered", "delivered", "completed", "damaged", "attempts",
                  "actions", "attempts_per_item", "cycle_time_s", "outcomes", "reason")
#: Wall-clock fields of an episode record (``episode_timings.csv``), s and ms.
TIMING_FIELDS = ("compute_s", "planning_ms_per_iteration")


@dataclass(frozen=True)
class EpisodeConfig:
    ranking: Ranking = DEFAULT_RANKING
    stiffness: str = "planned"  # planned | low | medium | high
    finger_planner: bool = True
    n_objects: int = 12
    order_size: int = 5
    camera: str = "structured-light"  # structured-light | ideal (the simulated camera's model)

    @property
    def label(self) -> str:
        parts = [self.ranking, f"stiffness={self.stiffness}"]
        if not self.finger_planner:
            parts.append("no-fingers")
        if self.camera != "structured-light":
            parts.append(f"camera={self.camera}")
        return " ".join(parts)


#: The configurations ``--compare`` runs side by side.
ABLATIONS: tuple[EpisodeConfig, ...] = (
    EpisodeConfig(),
    EpisodeConfig(ranking="paper"),
    EpisodeConfig(ranking="capability"),
    EpisodeConfig(ranking="neighborhood"),
    EpisodeConfig(stiffness="low"),
    EpisodeConfig(stiffness="medium"),
    EpisodeConfig(stiffness="high"),
    EpisodeConfig(finger_planner=False),
)


def _check_choice(name: str, value: str, known: tuple[str, ...]) -> None:
    if value not in known:
        raise ValidationError(name, f"{value!r} is not available (available: {', '.join(known)})")


@dataclass(frozen=True)
class EpisodeKey:
    """What an episode is a function of. ``suite`` in :data:`SUITES`, ``cell`` in :data:`CELLS`."""

    seed: int
    config: EpisodeConfig = field(default_factory=EpisodeConfig)
    suite: str = "exp3"
    cell: str = "sim"

    def __post_init__(self) -> None:
        _check_choice("suite", self.suite, SUITES)
        _check_choice("cell", self.cell, CELLS)

    def as_dict(self) -> dict:
        return {"suite": self.suite, "cell": self.cell, "seed": self.seed, "settings": asdict(self.config)}

    @property
    def id(self) -> str:
        """Canonical text of the key: two keys run the same episode iff their ids are equal."""
        return _key_id(self.as_dict())


def _key_id(key: dict) -> str:
    return json.dumps(key, sort_keys=True, separators=(",", ":"))


def run_episode(key: EpisodeKey, cache_dir: Path | None = None) -> dict:
    """One full order of the episode ``key``; returns its record (JSON-ready).

    The record holds the key (``key``, ``suite``, ``cell``, ``config``, ``seed``), the
    outcome fields of :data:`EPISODE_FIELDS` and the wall-clock :data:`TIMING_FIELDS`.
    ``cache_dir``: folder of cached capability maps; None keeps a map that is not
    shipped in memory for this episode only.
    """

    config, seed = key.config, key.seed
    catalog = load_default_catalog()
    doc = suite_bin(key.suite, seed, catalog, n_objects=config.n_objects, order_size=config.order_size)
    scene = load_scene(doc, catalog)
    cell = build_scene_cell(scene, cell=key.cell, seed=seed, camera_model=config.camera)
    planner = Planner(capability_for=CapabilityResolver(CapabilityMaps(cache_dir, progress=False)), store=None,
                      config=planner_config(config))
    actions = ActionCounter()
    runner = OrderRunner(
        planner,
        cell,
        lambda: catalog,
        recorder=actions,
        config=RunnerConfig(ranking=config.ranking, stiffness=config.stiffness, finger_planner=config.finger_planner),
    )
    order = order_from_types(list(doc["order"]))
    planner.capability_for(scene).prepare()  # the cell's start-up: its map read and ready, outside the timing
    t0 = time.perf_counter()
    order = runner.run(order).to_dict()
    compute_s = time.perf_counter() - t0
    cell.close()
    items = order["items"]
    delivered = [it for it in items if it["state"] == "delivered"]
    attempts = order["attempts"]
    plan_ms = [a.get("plan_ms", 0.0) for a in attempts]
    return {
        "key": key.as_dict(),
        "suite": key.suite,
        "cell": key.cell,
        "seed": seed,
        "config": config.label,
        "ordered": len(items),
        "delivered": len(delivered),
        "completed": order["state"] == "completed",
        "damaged": sum(it["state"] == "damaged" for it in items),
        "attempts": len(attempts),
        "actions": actions.count,
        "attempts_per_item": (len(attempts) + actions.count) / len(items) if items else 0.0,
        "cycle_time_s": sum(a.get("duration_s", 0.0) for a in attempts) / max(1, len(delivered)),
        "planning_ms_per_iteration": statistics.mean(plan_ms) if plan_ms else 0.0,
        "plan_ms": plan_ms,
        "compute_s": compute_s,
        "outcomes": [a["outcome"] for a in attempts],
        "items": [{"type": it["type"], "state": it["state"], "attempts": it.get("attempts", 0)} for it in items],
        "never_attempted": sum(1 for it in items if it["state"] != "delivered" and not it.get("attempts")),
        "reason": order.get("reason"),
    }


def planner_config(config: EpisodeConfig) -> PlannerConfig:
    """The planner parameters of an episode configuration. Without the finger planner
    (``finger_planner`` False) no hand rotation or wider opening is searched, in the
    world model as on the depth image: a top grasp keeps the paper's hand across the
    object's minor axis at the default opening, or its mirror (the two orientations of
    the same grasp axis); its fingertips are still scored where they land, for the
    ranking and the stiffness."""
    if config.finger_planner:
        return DEFAULT_CONFIG
    return dataclasses.replace(DEFAULT_CONFIG, fingers=dataclasses.replace(
        DEFAULT_CONFIG.fingers, rotation_limit=0, opening_steps=0))


class ActionCounter(NullRecorder):
    """A recorder that keeps nothing but the number of pre-grasp actions run
    (``pregrasp`` events)."""

    def __init__(self) -> None:
        self.count = 0

    def event(self, order, kind: str, data: dict) -> None:
        if kind == "pregrasp":
            self.count += 1


class EpisodeLog:
    """The append-only episode log of a campaign folder: one JSON record per line.

    Each :meth:`append` writes one whole line with a single ``write`` on a file opened
    for appending and fsyncs it, so a killed campaign leaves whole lines only, except
    at worst a torn last line, which :meth:`load` drops (and cuts off the file).
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    def load(self) -> dict[str, dict]:
        """Records by :attr:`EpisodeKey.id`; cuts a torn last line off the file."""
        if not self.path.exists():
            return {}
        data = self.path.read_bytes()
        whole = data[: data.rfind(b"\n") + 1]
        if len(whole) != len(data):
            with self.path.open("r+b") as f:
                f.truncate(len(whole))
                os.fsync(f.fileno())
        records: dict[str, dict] = {}
        for line in whole.splitlines():
            if line.strip():
                rec = json.loads(line)
                records[_key_id(rec["key"])] = rec
        return records

    def reset(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.path.write_bytes(b"")

    def append(self, record: dict) -> None:
        line = (json.dumps(record, sort_keys=True, separators=(",", ":")) + "\n").encode()
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, line)
            os.fsync(fd)
        finally:
            os.close(fd)


def campaign_keys(seeds: Iterable[int], configs: Iterable[EpisodeConfig], *, suite: str = "exp3", cell: str = "sim") -> list[EpisodeKey]:
    """The episodes of a campaign: every configuration on every seed."""
    return [EpisodeKey(seed=s, config=c, suite=suite, cell=cell) for c in configs for s in seeds]


def stream_episodes(
    keys: Iterable[EpisodeKey], engine: Engine, *, cache_dir: Path | None = None,
    episode: Callable[..., dict] = run_episode,
) -> Iterator[dict]:
    """Records of ``keys`` in the order ``engine`` finishes them."""
    for _key, record in engine.imap_unordered(partial(episode, cache_dir=cache_dir), keys):
        yield record


@dataclass
class Campaign:
    """What :func:`run_campaign` did: the records of its keys, and how many it ran now."""

    records: list[dict]
    resumed: int
    ran: int


def run_campaign(
    keys: list[EpisodeKey],
    engine: Engine,
    out_dir: Path,
    *,
    resume: bool = False,
    progress: bool = True,
    cache_dir: Path | None = None,
    episode: Callable[..., dict] = run_episode,
) -> Campaign:
    """Run the episodes ``keys`` on ``engine``, logging each to ``out_dir/episodes.jsonl``.

    ``resume``: episodes already in the log are not run again; otherwise the log starts
    empty. ``episode`` is the episode function (tests swap it).
    """
    log = EpisodeLog(Path(out_dir) / LOG_NAME)
    done = log.load() if resume else {}
    if not resume:
        log.reset()
    todo = [k for k in keys if k.id not in done]
    bar = None
    if progress:
        bar = tqdm(total=len(keys), initial=len(keys) - len(todo), desc=f"episodes ({engine.name})", unit="episode")
    ran = 0
    try:
        for record in stream_episodes(todo, engine, cache_dir=cache_dir, episode=episode):
            log.append(record)
            done[_key_id(record["key"])] = record
            ran += 1
            if bar:
                bar.update()
    finally:
        if bar:
            bar.close()
    return Campaign(records=[done[k.id] for k in keys], resumed=len(keys) - len(todo), ran=ran)


def aggregate(episodes: list[dict], config: EpisodeConfig) -> dict:
    """The figures of a configuration over its episodes.

    ``success_rate`` is items delivered / ordered; ``attempts_per_item`` attempts /
    ordered; ``attempts_per_delivered_item`` attempts / delivered, both counting the
    pre-grasp actions run (``actions``) as attempts; ``failures_by_reason``
    counts failed attempts by the outcome observed, plus ``never_attempted`` for items
    given up without an attempt; ``delivered_by_type`` gives ``{ordered, delivered}``
    per catalog type; ``suite`` the episodes' suite.
    """
    ordered = sum(e["ordered"] for e in episodes)
    delivered = sum(e["delivered"] for e in episodes)
    actions = sum(e.get("actions", 0) for e in episodes)
    attempts = sum(e["attempts"] for e in episodes) + actions
    computes = sorted(e["compute_s"] for e in episodes)
    plans = sorted(ms for e in episodes for ms in e.get("plan_ms", ()))  # every planning iteration
    outcomes: dict[str, int] = {}
    by_type: dict[str, dict[str, int]] = {}
    for e in episodes:
        for o in e["outcomes"]:
            outcomes[o] = outcomes.get(o, 0) + 1
        for it in e.get("items", ()):
            t = by_type.setdefault(it["type"], {"ordered": 0, "delivered": 0})
            t["ordered"] += 1
            t["delivered"] += it["state"] == "delivered"
    failures = {k: v for k, v in sorted(outcomes.items()) if k != "delivered"}
    never = sum(e.get("never_attempted", 0) for e in episodes)
    if never:
        failures["never_attempted"] = never
    suites = sorted({e.get("suite", "exp3") for e in episodes})
    return {
        "suite": ",".join(suites),
        "config": config.label,
        "settings": asdict(config),
        "episodes": len(episodes),
        "items_ordered": ordered,
        "items_delivered": delivered,
        "success_rate": delivered / ordered if ordered else 0.0,
        "orders_completed": sum(e["completed"] for e in episodes),
        "actions": actions,
        "attempts_per_item": attempts / ordered if ordered else 0.0,
        "attempts_per_delivered_item": attempts / delivered if delivered else 0.0,
        "damaged": sum(e["damaged"] for e in episodes),
        "cycle_time_s_per_item": statistics.mean(e["cycle_time_s"] for e in episodes) if episodes else 0.0,
        "planning_ms_per_iteration": statistics.mean(e["planning_ms_per_iteration"] for e in episodes) if episodes else 0.0,
        "planning_ms_p50": statistics.median(plans) if plans else 0.0,
        "planning_ms_max": plans[-1] if plans else 0.0,
        "compute_s_per_episode_p50": computes[len(computes) // 2] if computes else 0.0,
        "compute_s_per_episode_max": computes[-1] if computes else 0.0,
        "outcomes": outcomes,
        "failures_by_reason": failures,
        "delivered_by_type": dict(sorted(by_type.items())),
        "per_episode": episodes,
    }


def _row_order(row: dict) -> tuple:
    return row["suite"], row["cell"], row["config"], row["seed"]


def episode_rows(records: Iterable[dict]) -> list[dict]:
    """Canonical ``episodes.csv`` rows (:data:`EPISODE_FIELDS`), sorted by (suite, cell, configuration, seed)."""
    rows = [{k: (";".join(r[k]) if k == "outcomes" else r[k]) for k in EPISODE_FIELDS} for r in records]
    return sorted(rows, key=_row_order)


def episodes_csv(records: Iterable[dict]) -> str:
    """Text of the canonical ``episodes.csv``: identical for the same episodes, whatever ran them."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=EPISODE_FIELDS, lineterminator="\n")
    w.writeheader()
    w.writerows(episode_rows(records))
    return buf.getvalue()


def write_results(results: list[dict], out_dir: Path) -> dict[str, str]:
    """The result files of the aggregates ``results`` (module docstring); returns their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    summary_csv = out_dir / "evaluation.csv"
    keys = ["suite", "config", "episodes", "items_ordered", "items_delivered", "success_rate", "orders_completed",
            "attempts_per_item", "attempts_per_delivered_item", "damaged", "cycle_time_s_per_item", "planning_ms_per_iteration",
            "planning_ms_p50", "planning_ms_max", "compute_s_per_episode_p50", "compute_s_per_episode_max"]
    with summary_csv.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in results:
            w.writerow({k: r[k] for k in keys})
    records = [e for r in results for e in r["per_episode"]]
    ep_csv = out_dir / "episodes.csv"
    ep_csv.write_text(episodes_csv(records))
    timings_csv = out_dir / "episode_timings.csv"
    tkeys = ("suite", "cell", "config", "seed", *TIMING_FIELDS)
    with timings_csv.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=tkeys, lineterminator="\n")
        w.writeheader()
        w.writerows(sorted(({k: e[k] for k in tkeys} for e in records), key=_row_order))
    js = out_dir / "evaluation.json"
    js.write_text(json.dumps(results, indent=2))
    return {"summary_csv": str(summary_csv), "episodes_csv": str(ep_csv), "timings_csv": str(timings_csv),
            "json": str(js), "log": str(out_dir / LOG_NAME)}


def bar_chart(results: list[dict], path: Path) -> str:
    """PNG: the success rate of each configuration, its attempts per delivered item,
    and its failed attempts by observed reason (stacked)."""
    # matplotlib (0.5 s of CPU to import) loads only when a chart is drawn, not with
    # every process that imports the CLI (a server and its planning processes)
    from matplotlib import colormaps
    from matplotlib.figure import Figure  # Agg canvas, no pyplot state

    labels = [r["config"] for r in results]
    reasons = sorted({k for r in results for k in r.get("failures_by_reason", {})})
    fig = Figure(figsize=(17, 4.8))
    a1, a2, a3 = fig.subplots(1, 3)
    a1.barh(labels, [100 * r["success_rate"] for r in results], color="#3a7bd5")
    a1.set_xlabel("items delivered / ordered (%)")
    a1.set_xlim(0, 100)
    a1.invert_yaxis()
    a2.barh(labels, [r.get("attempts_per_delivered_item", 0.0) for r in results], color="#e08e0b")
    a2.set_xlabel("attempts per delivered item")
    a2.invert_yaxis()
    a2.set_yticklabels([])
    left = [0.0] * len(results)
    cmap = colormaps["tab10"]
    for k, reason in enumerate(reasons):
        vals = [float(r.get("failures_by_reason", {}).get(reason, 0)) for r in results]
        a3.barh(labels, vals, left=left, color=cmap(k % 10), label=reason)
        left = [a + b for a, b in zip(left, vals)]
    a3.set_xlabel("failures by cause (attempts; items never attempted)")
    a3.invert_yaxis()
    a3.set_yticklabels([])
    if reasons:
        a3.legend(fontsize=7, loc="lower right")
    n = results[0]["episodes"] if results else 0
    suite = results[0].get("suite", "exp3") if results else ""
    fig.suptitle(f"suite {suite}: {n} generated bins per configuration (simulated cell)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return str(path)
