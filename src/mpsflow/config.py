"""Case files: a built-in case name or a TOML file, then ``key=value`` overrides.

A TOML case file names the built-in case it starts from and overrides any of its
parameters, nested sections as tables::

    case = "dam-break"
    particle_distance = 0.0073
    [sps]
    cs = 0.12

Precedence: the case's defaults, then the file, then the overrides (``--set sps.cs=0.1``
on the command line, keyword arguments in Python).  Everything is validated by the case's
pydantic model, strictly (``"0.1"`` is not a number), before anything runs.  Every error is
a :class:`~mpsflow.params.ParameterError` whose message is one line naming the key (or the
file), the value and what was expected.

:func:`to_toml` (from :mod:`mpsflow.schema`) writes parameters back as a case file.
"""

from __future__ import annotations

import difflib
import re
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from .cases import CaseDefinition, CaseSetup, all_cases, get_case
from .params import ParameterError, Parameters
from .schema import field_description, plain_value, section_field, to_toml
from .scheme import MOVED
from .trees import deep_merge, parse_value, set_dotted

__all__ = [
    "CaseBuildError",
    "CaseFileError",
    "ParameterError",
    "build_setup",
    "is_case_file",
    "load_case",
    "overrides_tree",
    "read_case_file",
    "resolve_parameters",
    "to_toml",
]

Overrides = Iterable[str] | Mapping[str, Any]


class CaseFileError(ParameterError):
    """A case file is missing, unreadable, not valid TOML or names no built-in case."""


class CaseBuildError(ParameterError):
    """A case's ``build()`` rejected parameters that are each valid on their own."""


# ------------------------------------------------------------------ reading a case


def _known_cases() -> str:
    return ", ".join(c.name for c in all_cases())


def is_case_file(case_or_path: str | Path) -> bool:
    """Whether ``case_or_path`` means a file rather than a built-in case name."""
    text = str(case_or_path)
    if isinstance(case_or_path, Path) or text.endswith(".toml") or "/" in text or "\\" in text:
        return True
    if text in {c.name for c in all_cases()}:
        return False
    return Path(text).is_file()


def _case(name: str) -> CaseDefinition:
    try:
        return get_case(name)
    except KeyError:
        raise ParameterError(
            f"unknown case '{name}' (built-in cases: {_known_cases()}; or give a .toml case file)"
        ) from None


def _toml_error(path: Path, text: str, exc: tomllib.TOMLDecodeError) -> CaseFileError:
    msg = str(exc)
    where = re.search(r" \(at line (\d+), column (\d+)\)$", msg)
    if where:
        line, reason = where.group(1), f"{msg[: where.start()]} (column {where.group(2)})"
    else:
        line = str(max(1, len(text.splitlines())))
        reason = msg.replace(" (at end of document)", " (at the end of the file)")
    return CaseFileError(f"{path}:{line}: not valid TOML: {reason[:1].lower()}{reason[1:]}")


def read_case_file(path: str | Path) -> tuple[str, dict]:
    """``(case name, parameter tree)`` of a TOML case file; the tree has no ``case`` key."""
    path = Path(path)
    if not path.exists():
        raise CaseFileError(f"case file '{path}' does not exist")
    if not path.is_file():
        raise CaseFileError(f"case file '{path}' is not a file")
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise CaseFileError(f"cannot read case file '{path}': {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise CaseFileError(f"{path}: not valid TOML: not UTF-8 text (byte {exc.start})") from None
    try:
        tree = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _toml_error(path, text, exc) from None
    name = tree.pop("case", None)
    if name is None:
        raise CaseFileError(f"{path}: missing key 'case' naming the built-in case to start from"
                            f" (built-in cases: {_known_cases()})")
    if not isinstance(name, str):
        raise CaseFileError(f"{path}: 'case' must be the name of a built-in case, got {name!r}")
    if name not in {c.name for c in all_cases()}:
        raise CaseFileError(f"{path}: unknown case '{name}' (built-in cases: {_known_cases()})")
    return name, tree


def _lookup(tree: Any, loc: Iterable) -> tuple[bool, Any]:
    for part in loc:
        if isinstance(tree, Mapping) and part in tree:
            tree = tree[part]
        elif isinstance(tree, list) and isinstance(part, int) and 0 <= part < len(tree):
            tree = tree[part]
        else:
            return False, None
    return True, tree


def _check_key(key: str, shown: str) -> str:
    key = key.strip()
    if not key or any(not part.strip() for part in key.split(".")):
        raise ParameterError(f"invalid override '{shown}': expected key=value, e.g. sps.cs=0.1")
    return key


def overrides_tree(overrides: Overrides = ()) -> dict:
    """A nested parameter tree from ``["sps.cs=0.1", ...]`` (values parsed as TOML literals)
    or from a mapping whose keys may be dotted and whose values may be nested mappings."""
    tree: dict = {}
    if isinstance(overrides, Mapping):
        for key, value in overrides.items():
            key = _check_key(str(key), str(key))
            value = plain_value(value)
            if isinstance(value, dict):
                _, existing = _lookup(tree, key.split("."))
                value = deep_merge(existing if isinstance(existing, dict) else {}, value)
            set_dotted(tree, key, value)
        return tree
    for item in [overrides] if isinstance(overrides, str) else overrides:
        if "=" not in item:
            raise ParameterError(f"invalid override '{item}': expected key=value, e.g. sps.cs=0.1")
        key, text = item.split("=", 1)
        set_dotted(tree, _check_key(key, item), parse_value(text.strip()))
    return tree


# ------------------------------------------------------------------ one-line errors


def _key(loc: Iterable) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _short(value: Any, limit: int = 60) -> str:
    text = repr(plain_value(value))
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _flatten(tree: Mapping, prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for k, v in tree.items():
        if isinstance(v, Mapping):
            flat.update(_flatten(v, f"{prefix}{k}."))
        else:
            flat[f"{prefix}{k}"] = v
    return flat


def mentioned_values(message: str, values: Mapping) -> str:
    """``"end_time = 0.1, start_time = 0.5"`` for the parameter names that ``message`` uses."""
    found = []
    for key, value in _flatten(values).items():
        match = re.search(rf"(?<![\w.]){re.escape(key)}(?!\w)", message)
        if match:
            found.append((match.start(), f"{key} = {_short(value)}"))
    return ", ".join(text for _, text in sorted(found))


def _defaults(model: type[BaseModel]) -> dict:
    return {name: plain_value(field.get_default(call_default_factory=True))
            for name, field in model.model_fields.items() if not field.is_required()}


_TABLE_ERRORS = ("model_type", "model_attributes_type", "dict_type")


def describe(err: ValidationError, model: type[BaseModel], tree: Mapping,
             file: Path | None = None, file_tree: Mapping | None = None,
             extra: Mapping | None = None) -> str:
    """One line for the first error in ``err`` (and how many others there are).

    ``file``/``file_tree``/``extra``: where the values came from, so that a bad key that
    only the file sets is reported as ``FILE: ...``.
    """
    errors = err.errors()
    first = errors[0]
    loc = tuple(first["loc"])
    key = _key(loc)
    kind = first["type"]
    msg = first["msg"].removeprefix("Value error, ")
    msg = msg[:1].lower() + msg[1:]
    owner, name = section_field(model, loc)
    if kind == "extra_forbidden":
        text = f"unknown parameter '{key}'"
        if key in MOVED:
            text += f" (it is '{MOVED[key]}' now: see docs/case-files.md)"
        elif owner is not None:
            close = difflib.get_close_matches(str(loc[-1]), list(owner.model_fields), n=1)
            if close:
                text += f" (did you mean '{_key(loc[:-1] + (close[0],))}'?)"
    elif kind == "missing":
        text = f"missing parameter '{key}'"
    elif not loc:
        got = mentioned_values(msg, deep_merge(_defaults(model), dict(tree)))
        text = f"invalid parameters: {msg}" + (f" (got {got})" if got else "")
    elif kind in _TABLE_ERRORS:
        table = f"a table [{key}]" + (" or a scheme name" if key == "scheme" else "")
        text = f"invalid value for '{key}': {_short(first.get('input'))} (expected {table})"
    else:
        text = f"invalid value for '{key}': {_short(first.get('input'))} ({msg})"
        description = field_description(owner, name) if owner and name else None
        if description and not isinstance(loc[-1], int):
            text += f"; {key}: {description}"
    if file is not None and _from_file(loc, msg, file_tree or {}, extra or {}):
        text = f"{file}: {text}"
    if len(errors) > 1:
        text += f" (and {len(errors) - 1} more)"
    return text


def _from_file(loc: tuple, msg: str, file_tree: Mapping, extra: Mapping) -> bool:
    """Whether the file, and no override, set the key at ``loc`` (or, for an error about
    several keys, one of the keys that ``msg`` names)."""
    if loc:
        return _lookup(file_tree, loc)[0] and not _lookup(extra, loc)[0]
    named = [k for k in _flatten(file_tree) if mentioned_values(msg, {k: 0})]
    return any(not _lookup(extra, k.split("."))[0] for k in named)


# ------------------------------------------------------------------ resolving


def load_case(case_or_path: str | Path,
              overrides: Overrides = ()) -> tuple[CaseDefinition, Parameters]:
    """The case definition and its validated parameters (defaults < file < overrides)."""
    file, file_tree = None, {}
    if is_case_file(case_or_path):
        file = Path(case_or_path)
        name, file_tree = read_case_file(file)
    else:
        name = str(case_or_path)
    case = _case(name)
    extra = overrides_tree(overrides)
    chosen = extra.pop("case", case.name)
    if chosen != case.name:
        raise ParameterError(f"invalid value for 'case': {chosen!r} (the case is chosen by its"
                             " name or by the case file, not by an override)")
    tree = deep_merge(file_tree, extra)
    model = case.parameters
    try:
        params = model.model_validate({**tree, "case": case.name}, strict=True)
    except ValidationError as err:
        raise ParameterError(describe(err, model, tree, file, file_tree, extra)) from None
    return case, params


def resolve_parameters(case_or_path: str | Path, overrides: Overrides = ()) -> Parameters:
    """The validated parameters of a built-in case or a case file, with overrides."""
    return load_case(case_or_path, overrides)[1]


def build_setup(case: CaseDefinition, params: Parameters) -> CaseSetup:
    """``case.build(params)``; a ``ValueError`` it raises becomes a one-line
    :class:`CaseBuildError` (the original is kept as its ``__cause__``)."""
    try:
        return case.build(params)
    except ParameterError:
        raise
    except ValidationError as err:
        text = describe(err, type(params), params.model_dump(mode="json"))
        raise CaseBuildError(f"case '{case.name}': {text}") from err
    except ValueError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        got = mentioned_values(msg, params.model_dump(mode="json"))
        raise CaseBuildError(f"case '{case.name}': {msg}" + (f" (got {got})" if got else "")) \
            from exc
