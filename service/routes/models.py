"""The built-in flat-system models."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Path

from models.values import json_ready
from service import examples as ex
from service.exact import ExactRoute
from service.responses import ERRORS, SERVICE_ERRORS
from service.schemas import ModelInfo, ModelList

router = APIRouter(prefix="/v1/models", tags=["models"], route_class=ExactRoute)


@router.get("", response_model=ModelList, operation_id="models_list",
            summary="Built-in models with parameters, units and defaults", responses=SERVICE_ERRORS)
def list_models() -> dict[str, Any]:
    from models.registry import list_models as registry_list

    return {"models": json_ready(registry_list())}


@router.get("/{name}", response_model=ModelInfo, operation_id="model_get", summary="One built-in model",
            responses=ERRORS)
def get_model(
    name: Annotated[str, Path(min_length=1, max_length=128, description="Model name (GET /v1/models).",
                              examples=[ex.MODEL_INFO["name"]])],
) -> dict[str, Any]:
    from models.registry import get_model as registry_get

    info: dict[str, Any] = json_ready(registry_get(name))
    return info
