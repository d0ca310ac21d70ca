"""pydantic validation errors as the one-line `ConfigError` messages the engine shows: the
dotted key, then the rule and the value given."""

from __future__ import annotations

from pydantic import BaseModel, ValidationError


def describe_error(err: ValidationError, model: type[BaseModel]) -> str:
    """The first error of validating ``model`` as one line; an unknown key lists the keys its
    table allows (the table's model is the field's annotation, so no second list of tables)."""
    e = err.errors()[0]
    loc = [str(p) for p in e["loc"] if not str(p).startswith(("function-after", "union"))]
    key = ".".join(loc) or "config"
    if e["type"] == "extra_forbidden":
        table = model if len(loc) == 1 else _section(model, loc[0])
        allowed = ", ".join(table.model_fields) if table is not None else ""
        return f"{key}: unknown key (allowed: {allowed})"
    msg = e["msg"]
    for prefix in ("Value error, ", "Input should be "):
        if msg.startswith(prefix):
            msg = ("must be " if prefix.startswith("Input") else "") + msg[len(prefix) :]
    if e["type"] in ("model_type", "dict_type", "value_error") or "input" not in e:
        return f"{key}: {msg}"
    return f"{key}: {msg}, got {e['input']!r}"


def _section(model: type[BaseModel], name: str) -> type[BaseModel] | None:
    field = model.model_fields.get(name)
    kind = field.annotation if field is not None else None
    return kind if isinstance(kind, type) and issubclass(kind, BaseModel) else None
