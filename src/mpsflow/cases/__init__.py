"""Built-in cases: each module defines its parameters (with defaults) and its geometry."""

from __future__ import annotations

from .base import REGISTRY, CaseDefinition, CaseSetup, register

__all__ = ["CaseDefinition", "CaseSetup", "all_cases", "get_case", "register"]


def _load_builtin() -> None:
    from . import couette, dam_break, hydrostatic, jet, lobovsky, poiseuille  # noqa: F401


def get_case(name: str) -> CaseDefinition:
    _load_builtin()
    try:
        return REGISTRY[name]
    except KeyError:
        known = ", ".join(sorted(REGISTRY))
        raise KeyError(f"unknown case '{name}' (built-in cases: {known})") from None


def all_cases() -> list[CaseDefinition]:
    _load_builtin()
    return [REGISTRY[k] for k in sorted(REGISTRY)]
