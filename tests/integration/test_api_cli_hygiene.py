"""CLI hygiene: a second ``graspstrat serve`` on a data directory in use ends with one
line of error (no traceback, nothing announced), and ``--json`` output into a pipe
closed early ends quietly."""

from __future__ import annotations

import re
import subprocess
import sys
import time

import pytest

from tests.doubles.server import ServerProcess, wait_order

pytestmark = pytest.mark.integration


def test_a_second_serve_on_the_same_data_directory_is_one_line(server: ServerProcess) -> None:
    from service.bench.load import free_port

    proc = subprocess.run(
        [sys.executable, "-m", "service.cli", "serve", "--port", str(free_port()), "--data-dir", str(server.data_dir)],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode != 0
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error:") and "already open" in lines[0]
    assert "Traceback" not in proc.stderr and "serving" not in proc.stderr


def test_json_into_a_closed_pipe_ends_quietly(tmp_path) -> None:
    cmd = (f"{sys.executable} -m service.cli plan service/data/scenarios/exp3-seed0.json --data-dir {tmp_path / 'data'} --json | head -c 10")
    proc = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, timeout=300)
    assert len(proc.stdout) == 10
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr, proc.stderr


def test_access_and_order_lines_in_the_common_log_format(orders_server: ServerProcess) -> None:
    posted = re.compile(r'"POST /api/orders HTTP/1\.1" 201 \d+')
    with orders_server.client() as c:
        c.get("/api/health", params={"x": "1"})
        before = len(posted.findall(orders_server.log_path.read_text()))
        oid = c.post("/api/orders", json={"items": [{"type": "lemon", "quantity": 1}]}).json()["id"]
        wait_order(c, oid)
    # The server is running: its line of the order's end may follow the state a moment later.
    deadline = time.monotonic() + 10.0
    while True:
        log = orders_server.log_path.read_text()
        if re.search(r'"ORDER ' + oid + r'" (completed|failed) ', log) or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    clf = r'\d+\.\d+\.\d+\.\d+ - - \[\d{2}/[A-Z][a-z]{2}/\d{4}:\d{2}:\d{2}:\d{2} \+0000\] '
    assert re.search(clf + r'"GET /api/health\?x=1 HTTP/1\.1" 200 \d+', log), log
    assert len(re.findall(clf + posted.pattern, log)) > before, log  # this test's order, in the server's log shared with other tests
    assert re.search(r'- - - \[[^\]]+\] "ORDER ' + oid + r'" queued items=1', log), log
    assert re.search(r'- - - \[[^\]]+\] "ORDER ' + oid + r'" (completed|failed) ', log), log
