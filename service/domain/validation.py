"""Translation of pydantic validation errors into the project's :class:`ValidationError`."""

from __future__ import annotations

from typing import Any, TypeVar

import pydantic

from service.errors import ValidationError

M = TypeVar("M", bound=pydantic.BaseModel)


def field_path(loc: tuple[Any, ...]) -> str:
    """``("objects", 2, "pose", "x")`` -> ``"objects[2].pose.x"``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def parse_model(model: type[M], data: Any, error: type[ValidationError] = ValidationError, prefix: str = "") -> M:
    """Validate ``data`` as ``model``; raise ``error`` naming the first bad field.

    Discriminator tags that pydantic adds to locations (e.g. ``'wall'`` for a union
    member) are dropped so the path is the one of the document.
    """
    try:
        return model.model_validate(data)
    except pydantic.ValidationError as exc:
        first = exc.errors()[0]
        loc = tuple(p for p in first["loc"] if not (isinstance(p, str) and p in _UNION_TAGS))
        path = field_path(loc)
        if prefix:
            path = f"{prefix}.{path}" if path else prefix
        msg = first["msg"]
        if first.get("type") == "extra_forbidden":
            msg = "unknown field"
        raise error(path, msg) from None


_UNION_TAGS = {"wall", "table"}  # tags of the constraint union (discriminator "kind")
