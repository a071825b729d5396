"""The query worker process (``python -m service.graph.sandbox_worker <memory_mb>``): its
limits, the read-only engine that runs one query at a time on the newest replica, and
the messages it exchanges with :class:`~service.graph.sandbox.QuerySandbox` (a 4-byte
big-endian length, then JSON).

See :mod:`service.graph.sandbox` for the whole picture; the worker checks every query
again with the rules of :mod:`service.graph.query_rules`.
"""

from __future__ import annotations

import json
import os
import resource
import select
import signal
import struct
import sys
import tempfile
import time
from typing import Any

import kuzu

from service.errors import QueryRefused
from service.graph import readonly
from service.graph.query_rules import check_plan, check_text, column_names

#: Address space of a worker when none is given (MiB).
DEFAULT_MEMORY_MB = 1024

_HEADER = struct.Struct(">I")
_MAX_MESSAGE = 256 * 1024 * 1024


# --------------------------------------------------------------------- messages


def write_message(stream: Any, obj: Any) -> None:
    data = json.dumps(obj, separators=(",", ":")).encode()
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def _read_exact(fd: int, n: int, deadline: float | None) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        if deadline is not None:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([fd], [], [], left)[0]:
                raise TimeoutError
        chunk = os.read(fd, n - len(buf))
        if not chunk:
            raise EOFError
        buf += chunk
    return bytes(buf)


def read_message(fd: int, deadline: float | None = None) -> Any:
    (n,) = _HEADER.unpack(_read_exact(fd, _HEADER.size, deadline))
    if n > _MAX_MESSAGE:
        raise EOFError
    return json.loads(_read_exact(fd, n, deadline))


# --------------------------------------------------------------------- the worker


def _limit(kind: int, soft: int) -> None:
    _, hard = resource.getrlimit(kind)
    if hard != resource.RLIM_INFINITY:
        soft = min(soft, hard)
    resource.setrlimit(kind, (soft, hard))


def _cpu_used() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _refusal(exc: Exception, timeout_s: float) -> str:
    msg = str(exc)
    if "Interrupted" in msg:
        return f"the query ran past the time limit of {timeout_s:g} s"
    if "read-only" in msg:
        return "the query would write; operator queries are read-only"
    if "Buffer manager exception" in msg or "bad_alloc" in msg or isinstance(exc, MemoryError):
        return "the query needs more memory than an operator query may use"
    return f"query failed: {msg}"


class _Engine:
    """The worker's read-only database handle (reopened when the replica changes)."""

    def __init__(self, memory_mb: int) -> None:
        self.memory_mb = memory_mb
        self.path: str | None = None
        self.db: Any = None
        self.conn: Any = None

    def open(self, path: str) -> Any:
        if path != self.path:
            if self.conn is not None:
                self.conn.close()
                self.db.close()
            self.db = kuzu.Database(
                path, read_only=True, buffer_pool_size=max(64, self.memory_mb // 4) * 1024 * 1024,
                max_db_size=1 << 32, max_num_threads=1,
            )
            self.conn = kuzu.Connection(self.db, num_threads=1)
            self.path = path
        return self.conn

    def handle(self, req: dict) -> dict:
        """One request: the text rules, then :meth:`execute`."""
        try:
            tokens = check_text(req["cypher"])
            params = readonly.check_params(req.get("params"))
        except QueryRefused as exc:
            return {"refused": str(exc)}
        except Exception as exc:  # noqa: BLE001 - parameters were checked by the service too
            return {"refused": f"bad parameters: {exc}"}
        _limit(resource.RLIMIT_CPU, int(_cpu_used() + float(req["timeout_s"]) + 2))
        return self.execute(
            req["path"], req["cypher"], params, timeout_s=float(req["timeout_s"]),
            row_limit=int(req["row_limit"]), max_bytes=int(req["max_bytes"]), tokens=tokens,
        )

    def execute(
        self, path: str, cypher: str, params: dict, *, timeout_s: float, row_limit: int, max_bytes: int,
        tokens: list[readonly.Token] | None = None,
    ) -> dict:
        """Run ``cypher`` on the read-only replica ``path`` after the plan check (the
        engine's own line of defence: it holds without the text rules)."""
        try:
            if tokens is None:
                tokens = readonly.tokenize(cypher)
            inner = cypher
            if tokens and tokens[0].kind == "word" and tokens[0].upper in ("EXPLAIN", "PROFILE") and len(tokens) > 1:
                inner = cypher[tokens[1].pos :]
            conn = self.open(path)
            conn.set_query_timeout(max(1, int(timeout_s * 1000)))
            plan = conn.execute("EXPLAIN " + inner, params)
            try:
                text = "\n".join(str(r[0]) for r in plan.get_all())
            finally:
                plan.close()
            check_plan(text)
            result = conn.execute(cypher, params)
        except QueryRefused as exc:
            return {"refused": str(exc)}
        except Exception as exc:  # noqa: BLE001 - Kùzu's errors are the operator's to read
            return {"refused": _refusal(exc, timeout_s)}
        if isinstance(result, list):  # several statements: refused by the guard already
            for r in result:
                r.close()
            return {"refused": "only one statement is allowed"}
        try:
            columns = list(result.get_column_names())
            written = column_names(cypher, tokens) if inner is cypher else None
            if written is not None and len(written) == len(columns):
                columns = written
            rows: list = []
            size = 0
            truncated = False
            while result.has_next():
                if len(rows) >= row_limit:
                    truncated = True
                    break
                row = [readonly.to_json(v) for v in result.get_next()]
                size += len(json.dumps(row, separators=(",", ":"))) + 1
                if size > max_bytes:
                    truncated = True
                    break
                rows.append(row)
        except Exception as exc:  # noqa: BLE001
            return {"refused": _refusal(exc, timeout_s)}
        finally:
            result.close()
        return {"columns": columns, "rows": rows, "truncated": truncated}


#: The first message of a worker, once it is set up and waits for requests.
READY = {"ready": True}


def worker_main(memory_mb: int) -> None:
    """The worker loop: limits, an empty working directory, one request at a time."""
    os.nice(10)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    os.chdir(tempfile.mkdtemp(prefix="graspstrat-query-"))
    _limit(resource.RLIMIT_AS, memory_mb * 1024 * 1024 + (1 << 32) + (1 << 30))
    _limit(resource.RLIMIT_FSIZE, 0)
    _limit(resource.RLIMIT_CORE, 0)
    engine = _Engine(memory_mb)
    out = sys.stdout.buffer
    fd = sys.stdin.fileno()
    write_message(out, READY)
    while True:
        try:
            req = read_message(fd)
        except (EOFError, OSError):
            return
        try:
            answer = engine.handle(req)
        except MemoryError:
            answer = {"refused": "the query needs more memory than an operator query may use"}
        write_message(out, answer)


if __name__ == "__main__":
    worker_main(int(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_MEMORY_MB)
