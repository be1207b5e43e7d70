"""Typed readers of TOML values for the scenario loader (private).

Each reader returns the value in the type the schema wants or raises a one-line
:class:`~vpf_sym.exceptions.ScenarioError` naming the table (``where``), the key, what is wrong
and how to fix it; unknown keys of a table come with close matches.
"""

from __future__ import annotations

import difflib
import math
from typing import Any

from vpf_sym.exceptions import ScenarioError

__all__ = ["Table", "gain", "number", "show", "vector"]


class Table:
    """A TOML table being consumed: typed getters that name ``where`` in their errors."""

    def __init__(self, data: Any, where: str, allowed: tuple[str, ...]):
        if not isinstance(data, dict):
            raise ScenarioError(f"must be a table, got {show(data)}", where)
        self.data = data
        self.where = where
        for key in data:
            if key not in allowed:
                close = difflib.get_close_matches(key, allowed, n=2)
                hint = f"did you mean {' or '.join(repr(c) for c in close)}?" if close else (
                    f"allowed keys: {', '.join(allowed)}"
                )
                raise ScenarioError(f"unknown key '{key}': {hint}", where)

    def has(self, key: str) -> bool:
        return key in self.data

    def _err(self, key: str, msg: str) -> ScenarioError:
        return ScenarioError(f"'{key}' {msg}", self.where)

    def required(self, key: str) -> Any:
        if key not in self.data:
            raise ScenarioError(f"missing required key '{key}'", self.where)
        return self.data[key]

    def string(self, key: str, default: str | None = None, choices: tuple[str, ...] = ()):
        if key not in self.data:
            return default
        value = self.data[key]
        if not isinstance(value, str):
            raise self._err(key, f"must be a string, got {show(value)}")
        if choices and value not in choices:
            close = difflib.get_close_matches(value, choices, n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            raise self._err(key, f"has unknown value '{value}': {hint}choose one of "
                            f"{', '.join(choices)}")
        return value

    def boolean(self, key: str, default: bool) -> bool:
        if key not in self.data:
            return default
        value = self.data[key]
        if not isinstance(value, bool):
            raise self._err(key, f"must be true or false, got {show(value)}")
        return value

    def number(self, key: str, default: float | None = None, *, positive: bool = False,
               nonnegative: bool = False) -> float | None:
        if key not in self.data:
            return default
        return number(self.data[key], key, self.where, positive=positive,
                       nonnegative=nonnegative)

    def integer(self, key: str, default: int | None = None) -> int | None:
        if key not in self.data:
            return default
        value = self.data[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise self._err(key, f"must be a positive integer, got {show(value)}")
        return value

    def vector(self, key: str, n: int | None = None, *, positive: bool = False,
               required: bool = False) -> tuple[float, ...] | None:
        if key not in self.data:
            if required:
                raise ScenarioError(f"missing required key '{key}'", self.where)
            return None
        return vector(self.data[key], key, self.where, n, positive=positive)


def show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def number(value: Any, key: str, where: str, *, positive: bool = False,
            nonnegative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"'{key}' must be a number, got {show(value)}", where)
    x = float(value)
    if not math.isfinite(x):
        raise ScenarioError(f"'{key}' must be finite, got {x}", where)
    if positive and x <= 0:
        raise ScenarioError(f"'{key}' must be > 0, got {x:g}", where)
    if nonnegative and x < 0:
        raise ScenarioError(f"'{key}' must be >= 0, got {x:g}", where)
    return x


def vector(value: Any, key: str, where: str, n: int | None = None, *,
            positive: bool = False) -> tuple[float, ...]:
    if not isinstance(value, list) or not value:
        raise ScenarioError(f"'{key}' must be a non-empty list of numbers, got {show(value)}",
                            where)
    out = tuple(number(v, f"{key}[{i}]", where, positive=positive) for i, v in enumerate(value))
    if n is not None and len(out) != n:
        raise ScenarioError(f"'{key}' must have {n} entries, got {len(out)}", where)
    return out


def gain(value: Any, key: str, where: str, n: int) -> float | tuple[float, ...]:
    """A PD gain: a positive number or a vector of ``n`` positive numbers."""
    if isinstance(value, list):
        return vector(value, key, where, n, positive=True)
    return number(value, key, where, positive=True)
