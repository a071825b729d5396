"""Load benchmark of the HTTP service (``graspstrat bench load``).

Starts its own server (``graspstrat serve``) on a free loopback port with a temporary
data directory and a random token, submits one order so the cell works in the
background, then runs ``clients`` threads for ``duration`` seconds (loopback only; at
most :data:`MAX_CLIENTS` clients, :data:`MAX_DURATION_S` seconds and
:data:`MAX_REQUESTS` requests). Each client loops, without pause, over: ``POST
/api/plan`` with the reference scene exp3-seed0, ``GET /api/orders`` (and ``GET
/api/orders/{id}``), and a share of malformed requests (bad JSON, NaN, unknown fields
and types, wrong types, absurd quantities, deep nesting, invalid UTF-8, wrong content
type, an oversized body, a writing query, a missing token); its first three requests
are one malformed request, an order list and a plan. It prints per endpoint
the count and p50 / p95 / p99 / max latency (ms), the errors (a well-formed request
not answered 2xx, a malformed one not answered 4xx, or a transport failure) and the
5xx count, plus the medians of the plan's ``timing_ms`` parts and of the server-side
plan time (``server_total``, from the ``Server-Timing`` header). Exit code 0 when
there is no error and no 5xx.

``--targets`` (:func:`run_targets`) measures instead, on one server, the figures the
service is held to: plan throughput and latency with one client and with ``clients``
clients (plans only), and ``/api/health`` latency while ``clients`` clients plan and
an operator query runs into its 5 s limit, again and again. It prints a table (and
one JSON object with ``--json``).
"""

from __future__ import annotations

import json
import os
import random
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import numpy as np

from service.config import Settings
from service.errors import ValidationError

MAX_CLIENTS = 64
MAX_DURATION_S = 120.0
#: Requests sent at most in one run, whatever the duration.
MAX_REQUESTS = 50_000
#: Share of well-formed requests that are plans (the rest poll orders).
PLAN_SHARE = 0.5


def free_port(host: str = "127.0.0.1") -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def start_server(data_dir: Path, port: int, token: str | None, *, log_level: str = "warning", extra_env: dict | None = None):
    """A ``graspstrat serve`` subprocess on 127.0.0.1:``port``; returns the Popen."""
    env = dict(os.environ)
    env.pop("GRASPSTRAT_TOKEN", None)
    if token:
        env["GRASPSTRAT_TOKEN"] = token
    env.update(extra_env or {})
    cmd = [sys.executable, "-m", "service.cli", "serve", "--host", "127.0.0.1", "--port", str(port),
           "--data-dir", str(data_dir), "--log-level", log_level]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def wait_healthy(base: str, proc: subprocess.Popen | None = None, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
            raise RuntimeError(f"the server exited with {proc.returncode}: {err[-2000:]}")
        try:
            if httpx.get(f"{base}/api/health", timeout=2.0).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    raise TimeoutError(f"no healthy server at {base} after {timeout} s")


def stop_server(proc: subprocess.Popen, timeout: float = 15.0) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    if proc.stderr:
        proc.stderr.close()
    return int(proc.returncode)


def malformed_requests(scene: dict) -> list[tuple[str, str, str, dict, bytes | None]]:
    """(label, method, path, headers, body) of requests the service must refuse with 4xx."""
    j = {"content-type": "application/json"}

    def body(obj: Any) -> bytes:
        return json.dumps(obj).encode()

    return [
        ("bad:invalid-json", "POST", "/api/orders", j, b'{"items": [{"type": "apple",'),
        ("bad:nan", "POST", "/api/orders", j, b'{"items": [{"type": "apple", "quantity": NaN}]}'),
        ("bad:unknown-type", "POST", "/api/orders", j, body({"items": [{"type": "durian", "quantity": 1}]})),
        ("bad:quantity-0", "POST", "/api/orders", j, body({"items": [{"type": "apple", "quantity": 0}]})),
        ("bad:quantity-huge", "POST", "/api/orders", j, body({"items": [{"type": "apple", "quantity": 10**9}]})),
        ("bad:wrong-type", "POST", "/api/orders", j, body({"items": "apple"})),
        ("bad:unknown-field", "POST", "/api/orders", j, body({"items": [{"type": "apple", "quantity": 1}], "rush": True})),
        ("bad:deep", "POST", "/api/plan", j, b'{"scene": ' + b"[" * 5000 + b"]" * 5000 + b"}"),
        ("bad:utf8", "POST", "/api/plan", j, b'{"scene": "\xff\xfe"}'),
        ("bad:content-type", "POST", "/api/plan", {"content-type": "text/plain"}, body({"scene": scene})),
        ("bad:scene", "POST", "/api/plan", j, body({"scene": {**scene, "objects": [{"id": "x", "type": "apple", "pose": {"x": 9.0, "y": 0.0}}]}})),
        ("bad:ranking", "POST", "/api/plan", j, body({"scene": scene, "ranking": "random"})),
        ("bad:query-write", "POST", "/api/query", j, body({"cypher": "MATCH (n) DETACH DELETE n"})),
        ("bad:huge", "POST", "/api/orders", j, b'{"items": "' + b"a" * 2_500_000 + b'"}'),
        ("bad:no-token", "POST", "/api/orders", {**j, "authorization": ""}, body({"items": [{"type": "apple"}]})),
        ("bad:not-found", "GET", "/api/orders/ord-doesnotexist", {}, None),
    ]


@dataclass
class Sample:
    label: str
    ms: float
    status: int
    ok: bool


@dataclass
class LoadResult:
    samples: list[Sample] = field(default_factory=list)
    plan_timing: list[dict] = field(default_factory=list)
    transport_errors: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock)

    def add(self, s: Sample, timing: dict | None = None) -> None:
        with self.lock:
            self.samples.append(s)
            if timing:
                self.plan_timing.append(timing)


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values, float), q)) if values else float("nan")


def summarise(res: LoadResult, duration: float) -> dict:
    by: dict[str, list[Sample]] = {}
    for s in res.samples:
        key = "malformed" if s.label.startswith("bad:") else s.label
        by.setdefault(key, []).append(s)
    endpoints = {}
    for k, ss in sorted(by.items()):
        ms = [s.ms for s in ss]
        endpoints[k] = {
            "count": len(ss),
            "p50_ms": round(_pct(ms, 50), 2),
            "p95_ms": round(_pct(ms, 95), 2),
            "p99_ms": round(_pct(ms, 99), 2),
            "max_ms": round(max(ms), 2),
            "errors": sum(not s.ok for s in ss),
        }
    parts: dict[str, list[float]] = {}
    for t in res.plan_timing:
        for k, v in t.items():
            parts.setdefault(k, []).append(float(v))
    errors = sum(not s.ok for s in res.samples) + res.transport_errors
    bad_labels = sorted({s.label for s in res.samples if not s.ok})
    return {
        "duration_s": round(duration, 2),
        "requests": len(res.samples),
        "throughput_rps": round(len(res.samples) / duration, 1) if duration > 0 else 0.0,
        "errors": errors,
        "server_errors_5xx": sum(s.status >= 500 for s in res.samples),
        "transport_errors": res.transport_errors,
        "error_labels": bad_labels,
        "endpoints": endpoints,
        "plan_timing_ms_p50": {k: round(_pct(v, 50), 3) for k, v in sorted(parts.items())},
    }


def _server_timing(header: str) -> dict[str, float]:
    """``server_total`` (ms) from the ``Server-Timing`` header of a plan answer: the
    whole plan call on the server, including scene validation and the depth render that
    ``timing_ms`` does not list."""
    for part in header.split(","):
        name, _, rest = part.strip().partition(";")
        if name == "total" and rest.startswith("dur="):
            try:
                return {"server_total": float(rest[4:])}
            except ValueError:
                return {}
    return {}


def run_clients(base: str, token: str | None, clients: int, duration: float, malformed_share: float, seed: int = 0) -> LoadResult:
    """Run the client threads against ``base``; returns every sample."""

    scene = json.loads(Settings(sim_scene="exp3-seed0").sim_scene_path().read_text())
    plan_body = json.dumps({"scene": scene}).encode()
    auth = {"authorization": f"Bearer {token}"} if token else {}
    bad = malformed_requests(scene)
    res = LoadResult()
    order_ids: list[str] = []
    with httpx.Client(base_url=base, timeout=30.0, headers=auth) as c:
        r = c.post("/api/orders", json={"items": [{"type": "apple", "quantity": 1}, {"type": "orange", "quantity": 1}]})
        if r.status_code == 201:
            order_ids.append(r.json()["id"])
    deadline = time.monotonic() + duration

    def client(i: int) -> None:
        rng = random.Random(seed * 1000 + i)
        # each client's first requests are a malformed one, an order list and a plan, so
        # that every kind is measured however short the run; then the shares apply
        first = [malformed_share, 0.999] + [0.0] * (malformed_share > 0)  # popped from the end: bad, orders, plan
        with httpx.Client(base_url=base, timeout=30.0) as c:
            # the first requests go out even past the deadline, so a loaded machine still measures each kind
            while (first or time.monotonic() < deadline) and len(res.samples) + res.transport_errors < MAX_REQUESTS:
                x = first.pop() if first else rng.random()
                t0 = time.perf_counter()
                timing = None
                try:
                    if x < malformed_share:
                        label, method, path, headers, body = rng.choice(bad)
                        h = {**auth, **headers} if "authorization" not in headers else {k: v for k, v in headers.items() if k != "authorization"}
                        r = c.request(method, path, headers=h, content=body)
                        ok = 400 <= r.status_code < 500
                    elif x < malformed_share + (1 - malformed_share) * PLAN_SHARE:
                        label = "POST /api/plan"
                        r = c.post("/api/plan", content=plan_body, headers={**auth, "content-type": "application/json"})
                        ok = r.status_code == 200
                        if ok:
                            timing = dict(r.json().get("timing_ms") or {})
                            timing.update(_server_timing(r.headers.get("server-timing", "")))
                    elif order_ids and rng.random() < 0.25:
                        label = "GET /api/orders/{id}"
                        r = c.get(f"/api/orders/{rng.choice(order_ids)}")
                        ok = r.status_code == 200
                    else:
                        label = "GET /api/orders"
                        r = c.get("/api/orders", params={"limit": 20})
                        ok = r.status_code == 200
                except httpx.HTTPError:
                    with res.lock:
                        res.transport_errors += 1
                    continue
                res.add(Sample(label, (time.perf_counter() - t0) * 1e3, r.status_code, ok), timing)

    threads = [threading.Thread(target=client, args=(i,), daemon=True) for i in range(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(duration + 60.0)
    return res


def print_report(summary: dict, clients: int) -> None:
    print(f"load: {clients} clients, {summary['duration_s']} s, {summary['requests']} requests "
          f"({summary['throughput_rps']} req/s)")
    print(f"{'endpoint':<24}{'count':>8}{'p50 ms':>10}{'p95 ms':>10}{'p99 ms':>10}{'max ms':>10}{'errors':>8}")
    for k, e in summary["endpoints"].items():
        print(f"{k:<24}{e['count']:>8}{e['p50_ms']:>10.2f}{e['p95_ms']:>10.2f}{e['p99_ms']:>10.2f}{e['max_ms']:>10.2f}{e['errors']:>8}")
    print(f"errors: {summary['errors']} (transport {summary['transport_errors']}); 5xx: {summary['server_errors_5xx']}"
          + (f"; failing: {', '.join(summary['error_labels'])}" if summary["error_labels"] else ""))
    if summary["plan_timing_ms_p50"]:
        print("plan timing_ms p50: " + ", ".join(f"{k} {v:.2f}" for k, v in summary["plan_timing_ms_p50"].items()))


def _check(clients: int, duration: float) -> None:
    if not 1 <= clients <= MAX_CLIENTS:
        raise ValidationError("clients", f"must be between 1 and {MAX_CLIENTS}")
    if not 1.0 <= duration <= MAX_DURATION_S:
        raise ValidationError("duration", f"must be between 1 and {MAX_DURATION_S:g} s")


@contextmanager
def private_server() -> Iterator[tuple[str, str]]:
    """A healthy ``graspstrat serve`` on a free loopback port with a temporary data
    directory and a random token: ``(base URL, token)``; stopped afterwards."""
    token = secrets.token_urlsafe(24)
    with tempfile.TemporaryDirectory(prefix="graspstrat-bench-") as tmp:
        port = free_port()
        base = f"http://127.0.0.1:{port}"
        proc = start_server(Path(tmp) / "data", port, token)
        try:
            wait_healthy(base, proc)
            yield base, token
        finally:
            stop_server(proc)


def run_load_bench(*, clients: int = 8, duration: float = 10.0, as_json: bool = False, malformed_share: float = 0.1) -> int:
    _check(clients, duration)
    if not 0.0 <= malformed_share <= 0.5:
        raise ValidationError("malformed", "must be between 0 and 0.5")
    with private_server() as (base, token):
        t0 = time.monotonic()
        res = run_clients(base, token, clients, duration, malformed_share)
        elapsed = time.monotonic() - t0
    summary = summarise(res, elapsed)
    summary["clients"] = clients
    print_report(summary, clients)
    if as_json:
        print(json.dumps(summary))
    return 0 if summary["errors"] == 0 and summary["server_errors_5xx"] == 0 else 1


#: An operator query that runs until the sandbox kills it at its time limit (5 s).
LONG_QUERY = "WITH [1,2,3,4,5,6,7,8] AS l " + " ".join(["WITH l+l AS l"] * 21) + " RETURN size(l) AS n"


def _phase(base: str, token: str | None, *, clients: int, duration: float, long_query: bool, health: bool = False) -> dict:
    """Plans from ``clients`` threads for ``duration`` s; with ``long_query`` also the
    long operator query in a loop; with ``health`` (or ``long_query``) ``/api/health``
    polled every 20 ms."""
    health = health or long_query
    import httpx

    from service.config import Settings

    scene = json.loads(Settings(sim_scene="exp3-seed0").sim_scene_path().read_text())
    body = json.dumps({"scene": scene}).encode()
    auth = {"authorization": f"Bearer {token}"} if token else {}
    plan_ms: list[float] = []
    health_ms: list[float] = []
    failures = [0]
    lock = threading.Lock()
    stop = threading.Event()

    def planner() -> None:
        with httpx.Client(base_url=base, timeout=60.0, headers={**auth, "content-type": "application/json"}) as c:
            while not stop.is_set():
                t0 = time.perf_counter()
                r = c.post("/api/plan", content=body)
                with lock:
                    if r.status_code == 200:
                        plan_ms.append((time.perf_counter() - t0) * 1e3)
                    else:
                        failures[0] += 1

    def querier() -> None:
        with httpx.Client(base_url=base, timeout=60.0, headers=auth) as c:
            while not stop.is_set():
                c.post("/api/query", json={"cypher": LONG_QUERY})

    def poll_health() -> None:
        with httpx.Client(base_url=base, timeout=60.0) as c:
            while not stop.is_set():
                t0 = time.perf_counter()
                r = c.get("/api/health")
                with lock:
                    health_ms.append((time.perf_counter() - t0) * 1e3)
                    failures[0] += r.status_code != 200
                time.sleep(0.02)

    threads = [threading.Thread(target=planner, daemon=True) for _ in range(clients)]
    if long_query:
        threads.append(threading.Thread(target=querier, daemon=True))
    if health:
        threads.append(threading.Thread(target=poll_health, daemon=True))
    t0 = time.monotonic()
    for t in threads:
        t.start()
    time.sleep(duration)
    stop.set()
    for t in threads:
        t.join(70.0)
    elapsed = time.monotonic() - t0
    out = {
        "clients": clients, "plans": len(plan_ms), "plans_per_s": round(len(plan_ms) / elapsed, 2),
        "plan_p50_ms": round(_pct(plan_ms, 50), 1) if plan_ms else None,
        "plan_p95_ms": round(_pct(plan_ms, 95), 1) if plan_ms else None,
        "failures": failures[0],
    }
    if health:
        out.update(health_requests=len(health_ms), health_p50_ms=round(_pct(health_ms, 50), 1),
                   health_p95_ms=round(_pct(health_ms, 95), 1), health_max_ms=round(max(health_ms, default=0.0), 1))
    return out


def run_targets(*, clients: int = 8, duration: float = 10.0, as_json: bool = False) -> int:
    """The three phases of ``--targets`` on one private server; prints the table."""
    _check(clients, duration)
    with private_server() as (base, token):
        _wait_plan_workers(base)
        _phase(base, token, clients=1, duration=2.0, long_query=False)  # warm the caches of every worker
        idle = _phase(base, token, clients=0, duration=min(duration, 5.0), long_query=False, health=True)
        single = _phase(base, token, clients=1, duration=duration, long_query=False)
        many = _phase(base, token, clients=clients, duration=duration, long_query=False)
        loaded = _phase(base, token, clients=clients, duration=duration, long_query=True)
    ratio = many["plans_per_s"] / single["plans_per_s"] if single["plans_per_s"] else 0.0
    load = os.getloadavg()
    summary = {"idle": idle, "single": single, "many": many, "with_query": loaded, "throughput_ratio": round(ratio, 2),
               "cpus": os.cpu_count(), "load_avg": [round(x, 2) for x in load]}
    print(f"POST /api/plan (scene exp3-seed0), {duration:g} s per phase; {os.cpu_count()} CPUs, "
          f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    print(f"{'phase':<34}{'clients':>8}{'plans':>7}{'plans/s':>9}{'p50 ms':>9}{'p95 ms':>9}{'health p95':>12}")
    for name, row in (("health only (baseline)", idle), ("plans only", single), ("plans only", many), ("plans + 5 s operator query", loaded)):
        hp = f"{row['health_p95_ms']:.1f}" if "health_p95_ms" in row else "-"
        p50, p95 = (f"{row[k]:.1f}" if row[k] is not None else "-" for k in ("plan_p50_ms", "plan_p95_ms"))
        print(f"{name:<34}{row['clients']:>8}{row['plans']:>7}{row['plans_per_s']:>9.2f}{p50:>9}{p95:>9}{hp:>12}")
    print(f"throughput {clients} clients / 1 client: {ratio:.2f}x; health p50 {loaded['health_p50_ms']:.1f} ms, "
          f"max {loaded['health_max_ms']:.1f} ms over {loaded['health_requests']} requests")
    if as_json:
        print(json.dumps(summary))
    failures = idle["failures"] + single["failures"] + many["failures"] + loaded["failures"]
    return 0 if failures == 0 else 1


def _wait_plan_workers(base: str, timeout: float = 120.0) -> None:
    """Wait until the server's planning processes have started (health says so)."""
    import httpx

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        info = httpx.get(f"{base}/api/health", timeout=10.0).json()
        if (info.get("planning") or {}).get("ready", True):
            return
        time.sleep(0.2)
