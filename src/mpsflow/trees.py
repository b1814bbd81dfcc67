"""Parameter trees (nested dicts, as TOML gives them): dotted keys, merging, values."""

from __future__ import annotations

from typing import Any

from .errors import ParameterError


def set_dotted(tree: dict, key: str, value: Any) -> None:
    """``set_dotted(d, "sps.cs", 0.1)`` sets ``d["sps"]["cs"]``."""
    parts = key.split(".")
    node = tree
    for p in parts[:-1]:
        nxt = node.get(p)
        if nxt is None:
            nxt = node[p] = {}
        elif not isinstance(nxt, dict):
            raise ParameterError(f"invalid parameter '{key}': '{p}' is not a section")
        node = nxt
    node[parts[-1]] = value


def deep_merge(base: dict, extra: dict) -> dict:
    out = dict(base)
    for k, v in extra.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = v
    return out


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML literal syntax (numbers, booleans, arrays, quoted strings);
    anything else is a bare string."""
    import tomllib

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
