"""Declarative input rules: a dataclass field carries its own type, range and choices.

Every option a user can set (controller parameters, faults, bullet options, the robot table) is a
field of a frozen dataclass. Its type comes from the annotation; its range or choices from
`rule(...)`. One checker, `build`, turns a TOML table into an instance, so the rules are written once
and every message names the file, the key and what is expected:

    @dataclass(frozen=True)
    class Faults:
        latency: float = rule(0.0, lo=0.0, help="s before a broadcast reaches the neighbours")

    faults = build(Faults, table, src="run.toml", where="faults.")

A bool is never a number and a string is never a bool; floats must be finite unless
`finite=False`; ints must be whole (a TOML float like 3.0 is refused for an int field).
"""

from __future__ import annotations

import difflib
import functools
import math
import types
import typing
from dataclasses import MISSING, dataclass, field, fields, is_dataclass, replace
from typing import Any

from .errors import InputError


@dataclass(frozen=True)
class Rule:
    lo: float | None = None          # smallest accepted value (inclusive unless lo_open)
    hi: float | None = None          # largest accepted value (inclusive unless hi_open)
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple | None = None     # accepted values (strings, usually)
    finite: bool = True              # floats: refuse nan and inf
    help: str = ""                   # what the value means, for the message


def rule(default: Any = MISSING, *, default_factory: Any = MISSING, **kw: Any) -> Any:
    """A dataclass field whose value is checked by `build` / `check_fields` against Rule(**kw)."""
    return field(default=default, default_factory=default_factory, metadata={"rule": Rule(**kw)})


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    """The resolved annotations of a dataclass (cached: resolving them costs more than checking a whole table)."""
    return typing.get_type_hints(cls)


def check_keys(where: str, table: dict, allowed: set[str] | tuple[str, ...], src: str) -> None:
    """Refuse keys of `table` not in `allowed`, with a did-you-mean hint."""
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), sorted(allowed), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; accepted: {', '.join(sorted(allowed))}"
            raise InputError(f"{src}: unknown key {_shown(where + str(key))}{hint}")


def _kinds(annotation: Any) -> tuple[tuple[type, ...], bool]:
    """(accepted base types, None allowed) for an annotation such as `float`, `int | None`, `str`."""
    args = typing.get_args(annotation) if isinstance(annotation, types.UnionType) or \
        typing.get_origin(annotation) is typing.Union else (annotation,)
    optional = type(None) in args
    kinds = tuple(a for a in args if a in (bool, int, float, str))
    return kinds, optional


def _range_text(r: Rule) -> str:
    parts = []
    if r.lo is not None:
        parts.append(f"{'>' if r.lo_open else '>='} {r.lo:g}")
    if r.hi is not None:
        parts.append(f"{'<' if r.hi_open else '<='} {r.hi:g}")
    return " and ".join(parts)


def check_value(value: Any, annotation: Any, r: Rule | None, key: str, src: str) -> Any:
    """Check one value against its annotation and rule; return it (ints given for floats become floats)."""
    kinds, optional = _kinds(annotation)
    r = r or Rule()
    what = f" ({r.help})" if r.help else ""
    given = value

    def fail(expected: str) -> InputError:
        return InputError(f"{src}: {key} must be {expected}, got {_shown(given)}{what}")

    if value is None:
        if optional:
            return None
        raise fail(" or ".join(k.__name__ for k in kinds) or "a value")
    if not kinds:                                   # a type this checker does not know: leave it to the class
        return value
    if bool in kinds and isinstance(value, bool):
        pass
    elif isinstance(value, bool):
        raise fail(f"a {'number' if float in kinds or int in kinds else kinds[0].__name__}, not true/false")
    elif float in kinds and isinstance(value, (int, float)):
        value = float(value)
        if r.finite and not math.isfinite(value):
            raise fail("a finite number")
    elif int in kinds and isinstance(value, int) or str in kinds and isinstance(value, str):
        pass
    else:
        names = {bool: "true or false", int: "a whole number", float: "a number", str: "a string"}
        raise fail(" or ".join(names[k] for k in kinds))
    if r.choices is not None and value not in r.choices:
        raise fail("one of " + ", ".join(repr(c) for c in r.choices))
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        too_low = r.lo is not None and (value < r.lo or (r.lo_open and value == r.lo))
        too_high = r.hi is not None and (value > r.hi or (r.hi_open and value == r.hi))
        if too_low or too_high:
            raise fail(_range_text(r))
    return value


def _shown(value: Any, width: int = 80) -> str:
    """repr(value), cut to `width` characters (a message stays one readable line)."""
    text = repr(value)
    return text if len(text) <= width else text[: width - 5] + " ...)"


def check_fields(obj: Any, src: str, where: str = "") -> None:
    """Check every field of a dataclass instance against its annotation and rule (raises InputError)."""
    hints = _hints(type(obj))
    for f in fields(obj):
        check_value(getattr(obj, f.name), hints.get(f.name, Any), f.metadata.get("rule"), f"{where}{f.name}", src)


def build(cls: type, table: Any, *, src: str, where: str = "", base: Any = None) -> Any:
    """Validate a TOML table against dataclass `cls` and return an instance.

    `base` (an instance of cls, e.g. a preset) gives the values of keys the table leaves out;
    without it the field defaults do. Unknown keys, wrong types and out-of-range values raise
    InputError naming `src` and `where + key`.
    """
    assert is_dataclass(cls)
    if not isinstance(table, dict):
        raise InputError(f"{src}: [{where.rstrip('.')}] must be a table, got {table!r}")
    names = {f.name for f in fields(cls) if f.init}
    check_keys(where, table, names, src)
    hints = _hints(cls)
    by_name = {f.name: f for f in fields(cls)}
    if base is None:
        for f in fields(cls):
            if f.init and f.name not in table and f.default is MISSING and f.default_factory is MISSING:
                r = f.metadata.get("rule")
                what = f" ({r.help})" if r is not None and r.help else ""
                raise InputError(f"{src}: {where}{f.name} is required{what}")
    values = {k: check_value(v, hints.get(k, Any), by_name[k].metadata.get("rule"), f"{where}{k}", src)
              for k, v in table.items()}
    try:
        obj = replace(base, **values) if base is not None else cls(**values)
    except InputError as exc:
        message = str(exc)
        raise InputError(message if message.startswith(src) else f"{src}: {message}") from None
    except (TypeError, ValueError, OverflowError) as exc:
        raise InputError(f"{src}: [{where.rstrip('.')}]: {exc}") from None
    return obj


def number(src: str, key: str, value: Any, *, positive: bool = True, integer: bool = False) -> float:
    """A number (an integer if asked; > 0 if `positive`), finite and not a bool; InputError otherwise."""
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not isinstance(value, int)):
        raise InputError(f"{src}: {key} must be {kind}, got {_shown(value)}")
    if not math.isfinite(value):
        raise InputError(f"{src}: {key} must be finite, got {value!r}")
    if positive and value <= 0:
        raise InputError(f"{src}: {key} must be > 0, got {value!r}")
    return value
