"""A small declarative schema for YAML mappings: types, ranges, choices, defaults, 'did you mean' hints.

Every error is a :class:`ProblemError` whose message names the file, the key (dotted path), what was expected
and what was found, so the CLI can print one line and exit with code 2.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Any

REQUIRED = object()
QUOTE_CHARS = 80  # a message quotes at most this much of a bad value


def short(value: Any, limit: int = QUOTE_CHARS) -> str:
    """``repr`` of a value cut to about ``limit`` characters, so that a message stays one readable line."""
    try:
        text = repr(value)
    except RecursionError:
        text = f"<a deeply nested {type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


class ProblemError(ValueError):
    """Invalid user input (problem file, vehicle file, cycle file). The message is complete for the user."""


@dataclass(frozen=True)
class Field:
    """One key of a mapping.

    kind : 'number', 'int', 'str', 'bool', 'numbers' (list of numbers), 'mapping' (free-form), or 'path'.
    """

    kind: str
    default: Any = REQUIRED
    lo: float | None = None
    hi: float | None = None
    choices: tuple | None = None
    length: int | None = None
    min_length: int | None = None
    unit: str = ""
    increasing: bool = False
    decreasing: bool = False


def _fmt_range(f: Field) -> str:
    unit = f" {f.unit}" if f.unit and f.unit != "-" else ""
    if f.lo is not None and f.hi is not None:
        return f"a number in [{f.lo:g}, {f.hi:g}]{unit}"
    if f.lo is not None:
        return f"a number >= {f.lo:g}{unit}"
    if f.hi is not None:
        return f"a number <= {f.hi:g}{unit}"
    return f"a number{unit}"


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _check_number(x: Any, f: Field, where: str, src: str) -> float:
    if not _is_number(x):
        hint = ""
        if isinstance(x, str):
            try:
                float(x)
                hint = " (YAML reads numbers like 1e6 as text: write 1.0e+6)"
            except ValueError:
                pass
        raise ProblemError(f"{src}: key '{where}': expected {_fmt_range(f)}, got {short(x)}{hint}")
    x = float(x)
    if x != x or x in (float("inf"), float("-inf")):
        raise ProblemError(f"{src}: key '{where}': expected a finite number, got {short(x)}")
    if (f.lo is not None and x < f.lo) or (f.hi is not None and x > f.hi):
        raise ProblemError(f"{src}: key '{where}': expected {_fmt_range(f)}, got {x:g}")
    return x


def check_value(x: Any, f: Field, where: str, src: str) -> Any:
    if f.kind == "number":
        return _check_number(x, f, where, src)
    if f.kind == "int":
        if not isinstance(x, int) or isinstance(x, bool):
            raise ProblemError(f"{src}: key '{where}': expected an integer, got {short(x)}")
        _check_number(x, f, where, src)
        return int(x)
    if f.kind == "bool":
        if not isinstance(x, bool):
            raise ProblemError(f"{src}: key '{where}': expected true or false, got {short(x)}")
        return x
    if f.kind in ("str", "path"):
        if not isinstance(x, str) or not x.strip():
            raise ProblemError(f"{src}: key '{where}': expected a non-empty string, got {short(x)}")
        if f.choices is not None and x not in f.choices:
            hint = difflib.get_close_matches(x, [str(c) for c in f.choices], n=1)
            extra = f" (did you mean '{hint[0]}'?)" if hint else ""
            raise ProblemError(f"{src}: key '{where}': expected one of {', '.join(map(str, f.choices))}; "
                               f"got {short(x)}{extra}")
        return x
    if f.kind == "numbers":
        if not isinstance(x, list) or not all(_is_number(e) for e in x):
            raise ProblemError(f"{src}: key '{where}': expected a list of numbers, got {short(x)}")
        if f.length is not None and len(x) != f.length:
            raise ProblemError(f"{src}: key '{where}': expected a list of {f.length} numbers, got {len(x)}")
        if f.min_length is not None and len(x) < f.min_length:
            raise ProblemError(f"{src}: key '{where}': expected at least {f.min_length} numbers, got {len(x)}")
        vals = [_check_number(e, f, f"{where}[{i}]", src) for i, e in enumerate(x)]
        if f.increasing and any(b <= a for a, b in zip(vals, vals[1:], strict=False)):
            raise ProblemError(f"{src}: key '{where}': expected strictly increasing numbers, got {short(x)}")
        if f.decreasing and any(b >= a for a, b in zip(vals, vals[1:], strict=False)):
            raise ProblemError(f"{src}: key '{where}': expected strictly decreasing numbers, got {short(x)}")
        return vals
    if f.kind == "mapping":
        if not isinstance(x, dict):
            raise ProblemError(f"{src}: key '{where}': expected a mapping, got {short(x)}")
        return x
    raise AssertionError(f"unknown field kind {f.kind}")


def validate(data: Any, spec: dict, src: str, prefix: str = "") -> dict:
    """Check ``data`` against ``spec`` (values: Field or nested spec dict) and fill defaults."""
    where0 = prefix.rstrip(".") or "(top level)"
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ProblemError(f"{src}: key '{where0}': expected a mapping of keys, got {short(data)}")
    for key in data:
        if key not in spec:
            name = short(key)[1:-1] if isinstance(key, str) else short(key)
            if not spec:
                raise ProblemError(f"{src}: unknown key '{prefix}{name}': '{where0}' takes no keys here")
            hint = difflib.get_close_matches(str(key), list(spec), n=1)
            extra = f"; did you mean '{prefix}{hint[0]}'?" if hint else f"; allowed keys: {', '.join(spec)}"
            raise ProblemError(f"{src}: unknown key '{prefix}{name}'{extra}")
    out = {}
    for key, f in spec.items():
        where = f"{prefix}{key}"
        if isinstance(f, dict):
            out[key] = validate(data.get(key), f, src, where + ".")
            continue
        if key not in data or data[key] is None:
            if f.default is REQUIRED:
                raise ProblemError(f"{src}: missing required key '{where}'")
            out[key] = f.default
            continue
        out[key] = check_value(data[key], f, where, src)
    return out
