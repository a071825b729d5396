"""``graspstrat serve`` and ``graspstrat bench load``.

``serve`` runs the HTTP service with uvicorn. Flags override the environment
(``GRASPSTRAT_HOST``, ``GRASPSTRAT_PORT``, ``GRASPSTRAT_DATA_DIR``,
``GRASPSTRAT_TOKEN``, ...; see :class:`service.config.Settings`). It refuses (exit 2)
to listen on an address other than loopback without a token. Prefer
``GRASPSTRAT_TOKEN`` to ``--token``: a command line is visible to other users.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any


def settings_from_args(args: argparse.Namespace, names: tuple[str, ...]) -> Any:
    """:class:`Settings` from the environment, overridden by the flags that were given.

    Raises :class:`service.errors.ValidationError` naming the bad setting.
    """
    import pydantic

    from service.config import Settings
    from service.domain.validation import field_path
    from service.errors import ValidationError

    overrides = {n: getattr(args, n) for n in names if getattr(args, n, None) is not None}
    try:
        return Settings(**overrides)
    except pydantic.ValidationError as exc:
        first = exc.errors()[0]
        raise ValidationError(field_path(tuple(first["loc"])) or "settings", first["msg"]) from None


def cmd_serve(args: argparse.Namespace) -> int:
    from service.config import is_loopback_host

    settings = settings_from_args(
        args, ("host", "port", "data_dir", "token", "sim_scene", "log_level", "max_body_bytes")
    )
    if not is_loopback_host(settings.host) and settings.token is None:
        print(
            f"error: refusing to listen on {settings.host} (not a loopback address) without a token; "
            "set GRASPSTRAT_TOKEN (or --token) to a secret of at least 8 characters",
            file=sys.stderr,
        )
        return 2
    settings.sim_scene_path()  # fail now, naming the setting, rather than in the lifespan
    from service.api.app import check_adapters, create_app

    check_adapters(settings)
    import uvicorn

    app = create_app(settings)
    print(
        f"graspstrat: serving http://{_url_host(settings.host)}:{settings.port} "
        f"(data dir {settings.data_dir}, auth {'token' if settings.token else 'none'})",
        file=sys.stderr,
        flush=True,
    )
    config = uvicorn.Config(
        app,
        host=settings.host,
        port=settings.port,
        log_level=settings.log_level,
        timeout_graceful_shutdown=5,
        server_header=False,
        proxy_headers=False,
        access_log=settings.log_level in ("debug", "trace"),
    )
    server = uvicorn.Server(config)
    server.run()
    return 0 if server.started else 1


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host and not host.startswith("[") else host


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="run the HTTP service (REST API, event streams, web pages)")
    p.add_argument("--host", default=None, help="address to listen on (default 127.0.0.1; non-loopback needs a token)")
    p.add_argument("--port", type=int, default=None, help="TCP port (default 8000)")
    p.add_argument("--data-dir", dest="data_dir", default=None, help="data directory (default $GRASPSTRAT_DATA_DIR)")
    p.add_argument("--token", default=None, help="bearer token for mutating requests (prefer $GRASPSTRAT_TOKEN)")
    p.add_argument("--sim-scene", dest="sim_scene", default=None, help="ground truth of the simulated cell: name or file")
    p.add_argument("--max-body-bytes", dest="max_body_bytes", type=int, default=None, help="request body limit")
    p.add_argument("--log-level", dest="log_level", default=None, help="uvicorn log level (default info)")
    p.set_defaults(handler=cmd_serve)


def cmd_bench_load(args: argparse.Namespace) -> int:
    from service.api.bench import run_load_bench

    return run_load_bench(clients=args.clients, duration=args.duration, as_json=args.json, malformed_share=args.malformed)


def register_bench(bench_sub: argparse._SubParsersAction) -> None:
    p = bench_sub.add_parser("load", help="load test of the HTTP service on a private loopback server")
    p.add_argument("--clients", type=int, default=8, help="concurrent clients (1..64, default 8)")
    p.add_argument("--duration", type=float, default=10.0, help="seconds of load (1..120, default 10)")
    p.add_argument("--malformed", type=float, default=0.1, help="share of malformed requests (0..0.5, default 0.1)")
    p.add_argument("--json", action="store_true", help="print one JSON object as the last line")
    p.set_defaults(handler=cmd_bench_load)
