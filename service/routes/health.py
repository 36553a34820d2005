"""Liveness: answers from the event loop even while every worker computes."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from service.deps import ComputeDep, SettingsDep, StoreDep
from service.exact import ExactRoute
from service.schemas import Health
from service.store import STORAGE_ERRORS
from service.version import VERSION

router = APIRouter(tags=["health"], route_class=ExactRoute)


@router.get("/healthz", response_model=Health, summary="Service health, worker pool and store")
async def healthz(compute: ComputeDep, store: StoreDep, settings: SettingsDep) -> dict[str, Any]:
    results: int | None
    try:
        results = await compute.result_count()
    except STORAGE_ERRORS as exc:
        store.status.failure("read", exc)
        results = None
    status, reasons = compute.health()
    # status 200 either way: the service answers (a load balancer that wants full strength reads status)
    return {"status": status, "reasons": reasons, "version": VERSION, "workers": compute.pool.stats(),
            # the file name only: the absolute path tells a client about the server's file system
            "store": {"path": settings.cache_path.name, "results": results, **store.status.report()}}
