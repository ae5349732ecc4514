"""Strict JSON for the summaries and logs: the one sanitiser of NaN and inf (JSON has neither)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["json_safe"]


def json_safe(value: object) -> object:
    """A copy of `value` that `json.dumps` writes as strict JSON: NaN and inf become null."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, np.generic):
        return json_safe(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, (bool, int, str)):
        return value
    return str(value)
