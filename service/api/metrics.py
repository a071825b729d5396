"""Service metrics in the Prometheus text exposition format (version 0.0.4).

A small thread-safe registry of counters, gauges and histograms with labels, written
by hand (no client library). Series exposed at ``/metrics``:

- ``graspstrat_http_requests_total{method, route, status}``: requests answered.
- ``graspstrat_http_request_duration_seconds{method, route}``: latency histogram;
  ``route`` is the route template (``/api/orders/{order_id}``), ``unmatched`` otherwise.
- ``graspstrat_plan_duration_seconds{part}``: ``POST /api/plan`` time, ``part`` =
  ``total`` or a key of the plan's ``timing_ms`` (``world_model``, ``store``, ...).
- ``graspstrat_orders{state}``: orders by state (read from the store at scrape time).
- ``graspstrat_grasp_attempts{result}``: recorded grasp attempts by outcome, over every
  stored order (read at scrape time, so the figure survives restarts).
- ``graspstrat_order_events_streams``: open event streams.
- ``graspstrat_up_seconds``: time since the service started.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Iterable, Sequence

#: Latency buckets (s) for HTTP requests and plans.
DEFAULT_BUCKETS: tuple[float, ...] = (0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.075, 0.1, 0.15, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0)

CONTENT_TYPE = "text/plain; version=0.0.4; charset=utf-8"


def _escape_label(value: str) -> str:
    return value.replace("\\", "\\\\").replace("\n", "\\n").replace('"', '\\"')


def _labels(names: Sequence[str], values: Sequence[str], extra: tuple[str, str] | None = None) -> str:
    pairs = [f'{n}="{_escape_label(v)}"' for n, v in zip(names, values)]
    if extra is not None:
        pairs.append(f'{extra[0]}="{extra[1]}"')
    return "{" + ",".join(pairs) + "}" if pairs else ""


def _num(v: float) -> str:
    if math.isinf(v):
        return "+Inf" if v > 0 else "-Inf"
    if v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return repr(float(v))


class _Metric:
    kind = "untyped"

    def __init__(self, name: str, help_text: str, labels: Sequence[str] = ()) -> None:
        self.name = name
        self.help = help_text
        self.label_names = tuple(labels)
        self._lock = threading.Lock()

    def _key(self, labels: dict[str, str]) -> tuple[str, ...]:
        if set(labels) != set(self.label_names):
            raise ValueError(f"{self.name}: labels must be {self.label_names}, got {tuple(labels)}")
        return tuple(str(labels[n]) for n in self.label_names)

    def header(self) -> list[str]:
        return [f"# HELP {self.name} {self.help}", f"# TYPE {self.name} {self.kind}"]

    def render(self) -> list[str]:  # pragma: no cover - overridden
        raise NotImplementedError


class Counter(_Metric):
    kind = "counter"

    def __init__(self, name: str, help_text: str, labels: Sequence[str] = ()) -> None:
        super().__init__(name, help_text, labels)
        self._values: dict[tuple[str, ...], float] = {}

    def inc(self, amount: float = 1.0, **labels: str) -> None:
        if amount < 0:
            raise ValueError("a counter only goes up")
        key = self._key(labels)
        with self._lock:
            self._values[key] = self._values.get(key, 0.0) + amount

    def value(self, **labels: str) -> float:
        with self._lock:
            return self._values.get(self._key(labels), 0.0)

    def render(self) -> list[str]:
        with self._lock:
            items = sorted(self._values.items())
        return self.header() + [f"{self.name}{_labels(self.label_names, k)} {_num(v)}" for k, v in items]


class Gauge(_Metric):
    """A gauge whose values are set, or computed at scrape time by ``collect``."""

    kind = "gauge"

    def __init__(
        self,
        name: str,
        help_text: str,
        labels: Sequence[str] = (),
        collect: Callable[[], Iterable[tuple[dict[str, str], float]]] | None = None,
    ) -> None:
        super().__init__(name, help_text, labels)
        self._values: dict[tuple[str, ...], float] = {}
        self._collect = collect

    def set(self, value: float, **labels: str) -> None:
        with self._lock:
            self._values[self._key(labels)] = float(value)

    def inc(self, amount: float = 1.0, **labels: str) -> None:
        key = self._key(labels)
        with self._lock:
            self._values[key] = self._values.get(key, 0.0) + amount

    def dec(self, amount: float = 1.0, **labels: str) -> None:
        self.inc(-amount, **labels)

    def render(self) -> list[str]:
        if self._collect is not None:
            values = {self._key(lbl): float(v) for lbl, v in self._collect()}
        else:
            with self._lock:
                values = dict(self._values)
        return self.header() + [f"{self.name}{_labels(self.label_names, k)} {_num(v)}" for k, v in sorted(values.items())]


class Histogram(_Metric):
    kind = "histogram"

    def __init__(self, name: str, help_text: str, labels: Sequence[str] = (), buckets: Sequence[float] = DEFAULT_BUCKETS) -> None:
        super().__init__(name, help_text, labels)
        b = sorted(float(x) for x in buckets)
        if not b or any(not math.isfinite(x) for x in b):
            raise ValueError("buckets must be finite and non-empty")
        self.buckets = tuple(b)
        self._series: dict[tuple[str, ...], list[float]] = {}  # counts per bucket + [sum, count]

    def observe(self, value: float, **labels: str) -> None:
        if not math.isfinite(value):
            return
        key = self._key(labels)
        with self._lock:
            s = self._series.get(key)
            if s is None:
                s = self._series[key] = [0.0] * (len(self.buckets) + 2)
            for i, ub in enumerate(self.buckets):
                if value <= ub:
                    s[i] += 1
                    break
            s[-2] += value
            s[-1] += 1

    def count(self, **labels: str) -> int:
        with self._lock:
            s = self._series.get(self._key(labels))
            return int(s[-1]) if s else 0

    def render(self) -> list[str]:
        with self._lock:
            series = {k: list(v) for k, v in sorted(self._series.items())}
        lines = self.header()
        for key, s in series.items():
            cum = 0.0
            for i, ub in enumerate(self.buckets):
                cum += s[i]
                lines.append(f"{self.name}_bucket{_labels(self.label_names, key, ('le', _num(ub)))} {_num(cum)}")
            lines.append(f"{self.name}_bucket{_labels(self.label_names, key, ('le', '+Inf'))} {_num(s[-1])}")
            lines.append(f"{self.name}_sum{_labels(self.label_names, key)} {repr(s[-2])}")
            lines.append(f"{self.name}_count{_labels(self.label_names, key)} {_num(s[-1])}")
        return lines


class Registry:
    """Metrics in registration order; :meth:`render` gives the exposition text."""

    def __init__(self) -> None:
        self._metrics: list[_Metric] = []

    def register(self, metric: _Metric) -> _Metric:
        if any(m.name == metric.name for m in self._metrics):
            raise ValueError(f"metric {metric.name} already registered")
        self._metrics.append(metric)
        return metric

    def render(self) -> str:
        out: list[str] = []
        for m in self._metrics:
            try:
                out.extend(m.render())
            except Exception:  # noqa: BLE001 - one failing collector must not hide the others
                out.extend(m.header())
        return "\n".join(out) + "\n"


class ServiceMetrics:
    """The service's metrics (see module docstring). ``orders_source`` returns the
    stored orders for the scrape-time gauges."""

    def __init__(self, orders_source: Callable[[], list[dict]] | None = None, clock: Callable[[], float] | None = None) -> None:
        import time

        self._clock = clock or time.monotonic
        self._started = self._clock()
        self.orders_source = orders_source
        self.registry = Registry()
        r = self.registry
        self.requests = r.register(Counter("graspstrat_http_requests_total", "HTTP requests answered.", ("method", "route", "status")))
        self.latency = r.register(
            Histogram("graspstrat_http_request_duration_seconds", "HTTP request latency by route.", ("method", "route"))
        )
        self.plan_time = r.register(Histogram("graspstrat_plan_duration_seconds", "Planning time of POST /api/plan by part.", ("part",)))
        self.orders = r.register(Gauge("graspstrat_orders", "Stored orders by state.", ("state",), collect=self._orders_by_state))
        self.outcomes = r.register(
            Gauge("graspstrat_grasp_attempts", "Recorded grasp attempts by outcome.", ("result",), collect=self._outcomes)
        )
        self.streams = r.register(Gauge("graspstrat_order_events_streams", "Open order event streams."))
        self.streams.set(0)
        r.register(Gauge("graspstrat_up_seconds", "Seconds since the service started.", collect=lambda: [({}, self._clock() - self._started)]))
        self._orders_cache: tuple[float, list[dict]] | None = None

    def _stored_orders(self) -> list[dict]:
        now = self._clock()
        if self._orders_cache is not None and now - self._orders_cache[0] < 2.0:
            return self._orders_cache[1]
        orders = self.orders_source() if self.orders_source is not None else []
        self._orders_cache = (now, orders)
        return orders

    def _orders_by_state(self) -> list[tuple[dict[str, str], float]]:
        from service.execution.orders import ORDER_STATES

        counts = {s: 0 for s in ORDER_STATES}
        for o in self._stored_orders():
            counts[o.get("state", "unknown")] = counts.get(o.get("state", "unknown"), 0) + 1
        return [({"state": s}, float(n)) for s, n in counts.items()]

    def _outcomes(self) -> list[tuple[dict[str, str], float]]:
        counts: dict[str, int] = {}
        for o in self._stored_orders():
            for a in o.get("attempts") or []:
                key = str(a.get("outcome") or ("success" if a.get("success") else "unknown"))
                counts[key] = counts.get(key, 0) + 1
        return [({"result": k}, float(v)) for k, v in sorted(counts.items())]

    def observe_request(self, method: str, route: str, status: int, seconds: float) -> None:
        self.requests.inc(method=method, route=route, status=str(status))
        self.latency.observe(seconds, method=method, route=route)

    def observe_plan(self, total_s: float, timing_ms: dict | None) -> None:
        self.plan_time.observe(total_s, part="total")
        for k, v in (timing_ms or {}).items():
            if isinstance(v, (int, float)):
                self.plan_time.observe(float(v) / 1e3, part=str(k))

    def render(self) -> str:
        return self.registry.render()
