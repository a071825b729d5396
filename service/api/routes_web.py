"""The web pages: ``service/web/static/`` at ``/static`` and the pages
``service/web/pages/{index,catalog,world,cell}.html`` at ``/`` (the shop, also at
``/shop``), ``/catalog``, ``/world`` and ``/cell``. Files are looked up per request,
so pages added to the package are served without code changes; a missing page is a
404 (``/`` falls back to a link to the API docs).
"""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, FastAPI, HTTPException
from fastapi.responses import FileResponse, HTMLResponse
from starlette.staticfiles import StaticFiles

WEB_DIR = Path(__file__).resolve().parent.parent / "web"
PAGES = {"/shop": "index.html", "/catalog": "catalog.html", "/world": "world.html", "/cell": "cell.html"}

router = APIRouter(tags=["pages"], include_in_schema=False)

_FALLBACK = """<!doctype html><html lang="en"><head><meta charset="utf-8"><title>graspstrat</title></head>
<body><h1>graspstrat</h1><p>The service is running. See the <a href="/docs">API documentation</a>.</p></body></html>"""


def _page(name: str) -> FileResponse:
    path = WEB_DIR / "pages" / name
    if not path.is_file():
        raise HTTPException(status_code=404, detail=f"page {name} is not installed")
    return FileResponse(path, media_type="text/html", headers={"Cache-Control": "no-cache"})


@router.get("/", response_model=None)
def index() -> FileResponse | HTMLResponse:
    if (WEB_DIR / "pages" / "index.html").is_file():
        return _page("index.html")
    return HTMLResponse(_FALLBACK)


def _make(name: str):
    def handler() -> FileResponse:
        return _page(name)

    return handler


for _route, _file in PAGES.items():
    router.add_api_route(_route, _make(_file), methods=["GET"], response_class=FileResponse, name=f"page_{_file[:-5]}")


class _OptionalStaticFiles(StaticFiles):
    """Static files whose folder may be missing (404 until it exists)."""

    async def __call__(self, scope, receive, send) -> None:  # type: ignore[override]
        if scope["type"] == "http" and not Path(str(self.directory)).is_dir():
            from starlette.responses import JSONResponse

            await JSONResponse({"detail": "Not Found"}, status_code=404)(scope, receive, send)
            return
        await super().__call__(scope, receive, send)


def mount_static(app: FastAPI) -> None:
    """Serve ``service/web/static`` at ``/static`` (the folder may appear later)."""
    app.mount("/static", _OptionalStaticFiles(directory=WEB_DIR / "static", check_dir=False), name="static")
