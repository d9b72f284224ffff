"""The JSON documents the commands print and the Python API returns: one envelope for both.

A command with one result prints one object; a command with rows prints JSON Lines, one
object per row, each with its ``kind`` (``variant``, ``method``, ``topic``, ``summary``, ...).
Every document carries ``schema_version``. Numbers that are not finite become null (JSON has
no NaN).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

__all__ = ["JSON_SCHEMA_VERSION", "document", "finite", "plain", "plan_document"]

JSON_SCHEMA_VERSION = 1
"""Version of every JSON document and gain file the tool writes."""


def finite(value: Any) -> Any:
    """``value`` with every NaN or infinite float (at any depth) replaced by None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    return value


def document(doc: dict[str, Any], kind: str | None = None) -> dict[str, Any]:
    """``doc`` as printed: ``schema_version`` (and ``kind`` for a row) first, NaN as null."""
    head: dict[str, Any] = {"schema_version": JSON_SCHEMA_VERSION}
    if kind is not None:
        head["kind"] = kind
    done: dict[str, Any] = finite(head | doc)
    return done


def plain(value: Any) -> Any:
    """A (nested) dataclass as JSON-ready dicts and lists; NaN as None."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple | list):
        return [plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def plan_document(result: Any) -> dict[str, Any]:
    """What ``calib plan --json`` prints for a :class:`calib.plans.Plan`.

    The plan's measurement ``kind`` is ``measurement_kind``: ``kind`` names a JSON line's row.
    """
    doc: dict[str, Any] = plain(result)
    doc["measurement_kind"] = doc.pop("kind")
    return document(doc)
