"""The interactive page at ``/``: static files (no build step, nothing from another host) that call the API."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse

from service.exact import ExactRoute

STATIC_DIR = Path(__file__).resolve().parent.parent / "static"
# /static/docs is fastapi-offline's (Swagger UI and ReDoc)
ASSETS_URL = "/static/app"

# The page loads only its own files and talks only to this service; the browser enforces it.
CSP = ("default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' blob:; connect-src 'self'; "
       "base-uri 'none'; form-action 'none'; frame-ancestors 'none'")

router = APIRouter(route_class=ExactRoute)


@router.get("/", include_in_schema=False)
def page() -> FileResponse:
    return FileResponse(STATIC_DIR / "index.html", media_type="text/html",
                        headers={"Content-Security-Policy": CSP, "Cache-Control": "no-cache"})
