"""Operator queries in worker processes: a query can slow and crash only itself.

Kùzu (0.11) lets one process hold a database file read-write and refuses any other
opener, read-only ones included ("Could not set lock on file"), so a worker cannot open
the service's database while the service runs. The workers read a *replica* instead:
after a checkpoint the database file is self-contained, and :meth:`QuerySandbox.run`
copies it to ``<database>.replica/graph-<n>.kuzu`` when a query arrives, the database
changed since the last copy and that copy is older than ``max_staleness_s`` (0 by
default; the service sets its ``query_max_staleness_s``, 1 s; a ``CHECKPOINT`` under the store's lock, then a file
copy outside it: the copy costs the query itself, in proportion to the database's
size; nothing is copied while the data stays the same). So an operator query reads
the data as it was at most ``max_staleness_s`` seconds before the query arrived,
however often the service writes, and the service copies at most once per
``max_staleness_s``.
Each worker opens the newest replica with ``Database(path, read_only=True)`` and keeps
it open until a newer one appears; older replicas are unlinked (a worker still reading
one keeps its inode).

One worker (``python -m service.graph.sandbox_worker``, :mod:`service.graph.sandbox_worker`)
runs one query at a time::

    service process                         worker process (nice 10)
    ───────────────                         ────────────────────────
    guard (readonly) + depth limit  ──►     guard again (its own check, same rules)
                                            bracket depth <= MAX_DEPTH
                                            EXPLAIN: refuse plans with file, network,
                                              setting, database or transaction operators
                                            run with Kùzu's time limit, 1 thread
                                            rows <= row_limit, JSON bytes <= max_bytes
    wait <= timeout + grace         ◄──     {"columns", "rows", "truncated"} | {"refused"}
    past it: SIGKILL, new worker

A new worker's first message says it is ready; a query waits for it (up to
:data:`START_TIMEOUT_S`) before its time limit starts, so a worker started on a loaded
machine does not eat into the query's time.

Limits of the worker process (``resource.setrlimit``): address space ``memory_mb``,
CPU seconds (reset before each query to the time used + the time limit + 1 s), file
size 0 (``COPY ... TO`` cannot write a byte), and it works in an empty directory.
A worker that dies (segfault, out of memory, CPU limit) or answers late is replaced;
the request gets a :class:`~service.errors.QueryRefused` naming the limit.

Column names are those the operator wrote: the expression text of each ``RETURN``
item, or its alias (``RETURN labels(n)`` gives ``labels(n)``, not Kùzu's internal
rendering).
"""

from __future__ import annotations

import os
import queue
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

from service.errors import QueryRefused
from service.graph.query_rules import check_text
from service.graph.sandbox_worker import DEFAULT_MEMORY_MB, READY, read_message, write_message

#: Defaults of the limits.
DEFAULT_MAX_BYTES = 8 * 1024 * 1024
DEFAULT_WORKERS = 2
#: Age (s) up to which a replica serves queries although the database changed since.
DEFAULT_MAX_STALENESS_S = 0.0
#: Time a worker gets past the query's time limit before it is killed (s).
KILL_GRACE_S = 0.25
#: Time a new worker process gets to start (import the engine, set its limits), s; it
#: does not count against a query's time limit.
START_TIMEOUT_S = 60.0



class _Worker:
    def __init__(self, memory_mb: int) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "service.graph.sandbox_worker", str(int(memory_mb))],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        self.started = False

    def wait_started(self, deadline: float) -> None:
        """Read the worker's first message (:data:`READY`), once; raises
        ``TimeoutError`` past ``deadline``, ``EOFError`` when it ended first."""
        if self.started:
            return
        assert self.proc.stdout is not None
        if read_message(self.proc.stdout.fileno(), deadline) != READY:
            raise ValueError("the query worker did not start properly")
        self.started = True

    def ask(self, request: dict, deadline: float) -> dict:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        write_message(self.proc.stdin, request)
        return read_message(self.proc.stdout.fileno(), deadline)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        try:
            self.proc.wait(5)
        except subprocess.TimeoutExpired:  # pragma: no cover - SIGKILL is not ignored
            pass
        for s in (self.proc.stdin, self.proc.stdout):
            try:
                s.close()  # type: ignore[union-attr]
            except OSError:
                pass

    def death(self) -> str:
        rc = self.proc.poll()
        if rc is None:
            return ""
        if rc < 0:
            name = signal.Signals(-rc).name
            if -rc == signal.SIGXCPU:
                return "the query used more CPU time than its limit"
            if -rc in (signal.SIGSEGV, signal.SIGBUS):
                return f"the query crashed its worker process ({name}); it is too deep or too large"
            return f"the query's worker process ended ({name})"
        return f"the query's worker process ended (exit {rc}); the query needs more memory than allowed"


class QuerySandbox:
    """Run operator queries in worker processes on a read-only replica of ``db``.

    Args:
        db: the service's :class:`~service.graph.connection.Database`.
        workers: worker processes (queries beyond that wait for one).
        memory_mb: address-space limit of a worker (MiB).
        max_bytes: largest JSON size of the rows of one answer (more: ``truncated``).
        max_staleness_s: age (s) up to which the replica is read although the database
            changed since it was copied (0: copied for every query after a change).
    """

    def __init__(
        self, db: Any, *, workers: int = DEFAULT_WORKERS, memory_mb: int = DEFAULT_MEMORY_MB,
        max_bytes: int = DEFAULT_MAX_BYTES, max_staleness_s: float = DEFAULT_MAX_STALENESS_S,
    ) -> None:
        self._db = db
        self.max_staleness_s = float(max_staleness_s)
        #: Replicas copied so far.
        self.copies = 0
        self.memory_mb = int(memory_mb)
        self.max_bytes = int(max_bytes)
        self.replica_dir = Path(f"{db.path}.replica")
        self._idle: queue.Queue[_Worker] = queue.Queue()
        self._all: set[_Worker] = set()
        self._lock = threading.Lock()
        self._publish_lock = threading.Lock()
        self._generation = 0
        self._published: tuple | None = None
        self._published_at = 0.0  # time.monotonic() of the checkpoint the replica was copied after
        self._replica: Path | None = None
        self._closed = False
        self._size = int(workers)
        for _ in range(self._size):
            self._spawn()

    # -- workers ----------------------------------------------------------------------

    def _spawn(self) -> None:
        with self._lock:
            if self._closed:
                return
            w = _Worker(self.memory_mb)
            self._all.add(w)
        self._idle.put(w)

    def _retire(self, w: _Worker) -> None:
        w.kill()
        with self._lock:
            self._all.discard(w)
        threading.Thread(target=self._spawn, name="query-worker-spawn", daemon=True).start()

    def close(self) -> None:
        with self._lock:
            self._closed = True
            workers = list(self._all)
            self._all.clear()
        for w in workers:
            w.kill()

    # -- replica ----------------------------------------------------------------------

    def _state(self) -> tuple:
        out = []
        for p in (self._db.path, Path(f"{self._db.path}.wal")):
            try:
                st = os.stat(p)
                out.append((st.st_size, st.st_mtime_ns))
            except OSError:
                out.append(None)
        return tuple(out)

    def replica(self) -> Path:
        """The replica a query reads: the newest one, copied first when the database
        changed since it was copied and it is older than ``max_staleness_s``.

        Only the ``CHECKPOINT`` holds the store's lock; the copy holds
        :attr:`Database.query_lock`, which keeps other checkpoints (and closing) away
        while it reads, so the file is the checkpointed one: writes meanwhile go to the
        write-ahead log, not into the file.
        """
        with self._publish_lock:
            if self._replica is not None and (
                time.monotonic() - self._published_at < self.max_staleness_s or self._state() == self._published
            ):
                return self._replica
            # Lock order as in Database.close: the store's lock, then query_lock.
            with self._db.session():
                self._db.query_lock.acquire()
                try:
                    self._db.conn.execute("CHECKPOINT")
                except RuntimeError as exc:
                    self._db.query_lock.release()
                    raise QueryRefused(f"the graph cannot be read right now ({exc}); try again") from None
                state = self._state()
                checkpointed_at = time.monotonic()
            try:
                self._generation += 1
                self.replica_dir.mkdir(exist_ok=True)
                target = self.replica_dir / f"graph-{os.getpid()}-{self._generation}.kuzu"
                tmp = target.with_suffix(".tmp")
                shutil.copyfile(self._db.path, tmp)
                os.replace(tmp, target)
            finally:
                self._db.query_lock.release()
            self._published, self._published_at = state, checkpointed_at
            self.copies += 1
            for old in self.replica_dir.iterdir():
                if old != target:
                    try:
                        old.unlink()
                    except OSError:
                        pass
            self._replica = target
            return target

    # -- queries ----------------------------------------------------------------------

    def run(self, cypher: str, params: dict[str, Any], *, timeout_s: float, row_limit: int) -> dict[str, Any]:
        """One query; see the module docstring. Raises :class:`QueryRefused`."""
        check_text(cypher)
        deadline = time.monotonic() + timeout_s
        path = self.replica()
        try:
            w = self._idle.get(timeout=max(0.0, deadline - time.monotonic()))
        except queue.Empty:
            raise QueryRefused("every query worker is busy; try again") from None
        try:
            w.wait_started(time.monotonic() + START_TIMEOUT_S)
        except (TimeoutError, EOFError, OSError, ValueError):
            reason = w.death() or "a query worker process did not start"
            self._retire(w)
            raise QueryRefused(reason) from None
        request = {
            "path": str(path), "cypher": cypher, "params": params, "timeout_s": timeout_s,
            "row_limit": row_limit, "max_bytes": self.max_bytes,
        }
        try:  # the time limit runs from here: a worker's start does not count against it
            answer = w.ask(request, time.monotonic() + timeout_s + KILL_GRACE_S)
        except TimeoutError:
            self._retire(w)
            raise QueryRefused(f"the query ran past the time limit of {timeout_s:g} s") from None
        except (EOFError, OSError, ValueError):
            time.sleep(0.05)
            reason = w.death() or "the query's worker process ended"
            self._retire(w)
            raise QueryRefused(reason) from None
        self._idle.put(w)
        if "refused" in answer:
            raise QueryRefused(str(answer["refused"]))
        return answer
