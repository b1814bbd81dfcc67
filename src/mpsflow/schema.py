"""Parameters as text: a case's schema described key by key, and parameters written as TOML.

:func:`parameter_rows` lists every key of a parameter model with its type, allowed values,
default and description (from the pydantic ``Field`` definitions); the comments of a case
file written by :func:`to_toml` and the reference in ``docs/case-files.md`` both come from it.
:func:`to_toml` writes TOML itself (booleans, numbers, strings, arrays, tables): that is all
parameters need, and it keeps the comments next to their keys.
"""

from __future__ import annotations

import math
import re
import types
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel
from pydantic.fields import FieldInfo

from .params import Parameters


def plain_value(value: Any) -> Any:
    """NumPy numbers and arrays, tuples -> plain Python values (validation is strict)."""
    if hasattr(value, "tolist") and callable(value.tolist):
        return value.tolist()
    if isinstance(value, BaseModel):
        return value.model_dump(mode="json")
    if isinstance(value, tuple | list):
        return [plain_value(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): plain_value(v) for k, v in value.items()}
    return value


def _model_class(annotation: Any) -> type[BaseModel] | None:
    """The section model behind a field's annotation (``X`` or ``X | None``); a list of
    models (``[[probes]]``) is a plain key whose value is an array of inline tables."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    if typing.get_origin(annotation) in (list, tuple):
        return None
    models = [a for a in typing.get_args(annotation) if _model_class(a) is not None]
    return models[0] if len(models) == 1 else None


def section_field(model: type[BaseModel], loc: Iterable) -> tuple[type[BaseModel], str | None]:
    """The model that owns the key at ``loc`` and the field's name there (None: not a field)."""
    owner, name = model, None
    for part in loc:
        if name is not None:
            sub = _model_class(owner.model_fields[name].annotation)
            if sub is None:
                return owner, name
            owner, name = sub, None
        if not isinstance(part, str):
            return owner, name
        if part not in owner.model_fields:
            return owner, None
        name = part
    return owner, name


def field_description(model: type[BaseModel], name: str) -> str | None:
    """The field's description, from a parent class when a case redefines the field."""
    for cls in model.__mro__:
        field = getattr(cls, "model_fields", {}).get(name)
        if field is not None and field.description:
            return field.description
    return None


def _type_name(annotation: Any) -> str:
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    simple = {float: "float", int: "integer", bool: "boolean", str: "string"}
    if annotation in simple:
        return simple[annotation]
    if origin is Literal:
        return " or ".join(dict.fromkeys(simple.get(type(a), type(a).__name__) for a in args))
    if origin in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        name = " or ".join(_type_name(a) for a in rest)
        return f"{name}, optional" if len(rest) < len(args) else name
    if origin in (list, tuple):
        return f"array of {_type_name(args[0])}" if args else "array"
    if _model_class(annotation) is not None or origin is dict:
        return "table"
    return getattr(annotation, "__name__", str(annotation))


def _allowed(field: FieldInfo, name: str) -> str:
    annotation = field.annotation
    choices = [a for t in (annotation, *typing.get_args(annotation))
               if typing.get_origin(t) is Literal for a in typing.get_args(t)]
    if choices:
        return "one of " + ", ".join(toml_value(c) for c in choices)
    bounds = {k: getattr(m, k) for m in field.metadata for k in ("gt", "ge", "lt", "le")
              if getattr(m, k, None) is not None}
    lower = next(((bounds[k], op) for k, op in (("gt", "<"), ("ge", "<=")) if k in bounds), None)
    upper = next(((bounds[k], op) for k, op in (("lt", "<"), ("le", "<=")) if k in bounds), None)
    if lower and upper:
        return f"{lower[0]:g} {lower[1]} {name} {upper[1]} {upper[0]:g}"
    if lower:
        return f"{name} {lower[1].replace('<', '>')} {lower[0]:g}"
    if upper:
        return f"{name} {upper[1]} {upper[0]:g}"
    return ""


@dataclass(frozen=True)
class ParameterRow:
    """One key of a case's schema, as the documentation and the case file comments show it."""

    key: str  # dotted: "sps.cs"
    type: str
    allowed: str  # "0 < cfl <= 1", "one of ..." or ""
    default: str  # a TOML literal, "not set" or "required"
    description: str


def _default_text(field: FieldInfo) -> str:
    if field.is_required():
        return "required"
    value = field.get_default(call_default_factory=True)
    return "not set" if value is None else toml_value(value)


def parameter_rows(model: type[BaseModel], prefix: str = "",
                   defaults: BaseModel | None = None) -> list[ParameterRow]:
    """Every key of ``model`` (tables after the keys, recursively), in schema order.

    A table's defaults are those of the value its field defaults to (a case's own
    ``scheme``, say), else those of its model; ``defaults`` is that value for ``model``."""
    rows, tables = [], []
    for name, field in model.model_fields.items():
        sub = _model_class(field.annotation)
        given = getattr(defaults, name) if defaults is not None else None
        if sub is not None:
            if given is None and not field.is_required():
                given = field.get_default(call_default_factory=True)
            tables.append((name, sub, given if isinstance(given, BaseModel) else None))
            continue
        default = _default_text(field) if defaults is None else (
            "not set" if given is None else toml_value(plain_value(given)))
        rows.append(ParameterRow(f"{prefix}{name}", _type_name(field.annotation),
                                 _allowed(field, name), default,
                                 field_description(model, name) or ""))
    for name, sub, given in tables:
        rows.extend(parameter_rows(sub, f"{prefix}{name}.", given))
    return rows


def section_title(model: type[BaseModel]) -> str:
    """The first line of a section's docstring."""
    doc = (model.__doc__ or "").strip()
    return doc.splitlines()[0] if doc else ""


# ------------------------------------------------------------------ writing TOML

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
            "\r": "\\r"}


def toml_string(text: str) -> str:
    out = []
    for ch in text:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def toml_key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else toml_string(key)


def toml_value(value: Any) -> str:
    """A TOML literal: booleans, numbers, strings, arrays and inline tables."""
    value = plain_value(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return toml_string(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        inner = ", ".join(f"{toml_key(str(k))} = {toml_value(v)}" for k, v in value.items()
                          if v is not None)
        return "{ " + inner + " }" if inner else "{}"
    raise TypeError(f"cannot write {value!r} as TOML")


def _comment(row: ParameterRow) -> list[str]:
    facts = "; ".join(x for x in (row.type, row.allowed, f"default {row.default}") if x)
    if not row.description:
        return [f"# [{facts}]"]
    line = f"# {row.description}  [{facts}]"
    return [line] if len(line) <= 99 else [f"# {row.description}", f"#   [{facts}]"]


def _write_table(lines: list[str], model: type[BaseModel], values: Mapping, path: list[str],
                 commented: bool) -> None:
    rows = {r.key.rsplit(".", 1)[-1]: r for r in parameter_rows(model) if "." not in r.key}
    tables = []
    for name in model.model_fields:
        if not path and name == "case":
            continue
        value = values.get(name)
        sub = _model_class(model.model_fields[name].annotation)
        if sub is not None and isinstance(value, Mapping):
            tables.append((name, sub, value))
            continue
        if commented:
            lines.extend(_comment(rows[name]))
        if value is None:
            lines.append(f"# {toml_key(name)} =  (not set)")
        else:
            lines.append(f"{toml_key(name)} = {toml_value(value)}")
    for name, sub, value in tables:
        lines.append("")
        lines.append("[" + ".".join(toml_key(p) for p in [*path, name]) + "]")
        if commented and section_title(sub):
            lines.append(f"# {section_title(sub)}")
        _write_table(lines, sub, value, [*path, name], commented)


def to_toml(params: Parameters, commented: bool = True) -> str:
    """``params`` as a TOML case file that resolves back to the same parameters.

    ``commented``: a comment above every key with its description, type, allowed values
    and the case's default.  Keys that are not set are written as comments.
    """
    lines = []
    if commented:
        lines += [f"# mpsflow case file, starting from the built-in case '{params.case}'.",
                  "# Every key is optional: a key left out keeps the case's default.",
                  "# Run it with:  mpsflow run FILE.toml   (see docs/case-files.md)", ""]
        lines.append("# the built-in case this file starts from")
    lines.append(f"case = {toml_string(params.case)}")
    _write_table(lines, type(params), params.model_dump(mode="json"), [], commented)
    return "\n".join(lines) + "\n"
