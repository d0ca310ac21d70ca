"""A small TOML writer for experiment configs (the standard library only reads TOML).

Handles what configs hold: strings, bools, ints, floats, lists, and nested tables. Top-level
tables become `[section]` headers, deeper dicts and dicts inside lists become inline tables, so
an inline world (obstacle lists of dicts) round-trips through `tomllib.loads`. TOML has no
null: a key whose value is None is left out, which is what None means in configs and in the
world format ("not given", e.g. a world without a fixed start samples one every episode).
"""

from __future__ import annotations

import json
import math
from typing import Any


def dumps_toml(data: dict[str, Any]) -> str:
    """Serialise a dict of scalars and tables to TOML text."""
    lines: list[str] = []
    tables: list[tuple[str, dict[str, Any]]] = []
    for key, value in data.items():
        if value is None:
            continue
        if isinstance(value, dict):
            tables.append((key, value))
        else:
            lines.append(f"{_key(key)} = {_value(value)}")
    for name, table in tables:
        if lines:
            lines.append("")
        lines.append(f"[{_key(name)}]")
        for key, value in table.items():
            if value is not None:
                lines.append(f"{_key(key)} = {_value(value)}")
    return "\n".join(lines) + "\n"


def _key(key: str) -> str:
    if key and all(c.isalnum() or c in "_-" for c in key):
        return key
    return json.dumps(key)


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        items = (f"{_key(k)} = {_value(v)}" for k, v in value.items() if v is not None)
        return "{" + ", ".join(items) + "}"
    if value is None:
        raise ValueError("TOML has no null value: a list cannot hold None")
    raise ValueError(f"cannot write {type(value).__name__} to TOML")
