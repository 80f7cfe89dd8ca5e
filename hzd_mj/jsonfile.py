"""Validated JSON input files: the strict reader and the field-by-field validators that every
input file (gait files, sweep files) is parsed with. Every failure is a one-line
``SpecError`` that names the field (``gait.bezier.q2``) or the file, and says how to fix it;
unknown keys get the nearest valid key suggested. Standard library only.
"""

from __future__ import annotations

import difflib
import json
import math
import re
from pathlib import Path
from typing import Any, overload

from . import limits
from .errors import SpecError

__all__ = [
    "NAME_PATTERN", "decode", "join_path", "kind_of", "number", "numbers", "object_pairs", "parse_int",
    "read_json_file", "Section",
]

NAME_PATTERN = re.compile(r"[A-Za-z0-9_-]{1,64}")
"""A run or sweep name (it names a folder): matched with ``fullmatch``, so no trailing newline."""

class Section:
    """A JSON object at a dotted path, read key by key with type checks.

    Args (constructor):
      value: the decoded JSON value (SpecError unless an object).
      path: its dotted path (``"gait.bezier"``; "" at the top), for the messages.
      allowed: the valid keys (SpecError for any other, with the nearest suggested).
    Every reader raises a one-line ``SpecError`` naming ``path.key``. Numbers are in the unit the
    file's field documents (SI).
    """

    def __init__(self, value: Any, path: str, allowed: tuple[str, ...]):
        if not isinstance(value, dict):
            raise SpecError(f"{path}: expected a JSON object {{...}}, got {kind_of(value)}")
        for key in value:
            if key not in allowed:
                near = difflib.get_close_matches(key, allowed, n=1)
                hint = f"did you mean '{near[0]}'?" if near else f"valid keys: {', '.join(allowed)}"
                raise SpecError(f"{join_path(path, key)}: unknown key; {hint}")
        self.value, self.path = value, path

    def has(self, key: str) -> bool:
        """Whether the object gives ``key``."""
        return key in self.value

    @overload
    def number(self, key: str, default: float, *, positive: bool = False, nonzero: bool = False) -> float: ...
    @overload
    def number(self, key: str, default: None = None, *, positive: bool = False, nonzero: bool = False) -> float | None: ...

    def number(self, key: str, default: float | None = None, *, positive: bool = False, nonzero: bool = False) -> float | None:
        """The finite number at ``key`` as a float (``number``), or ``default`` when the key is missing.

        Args:
          key: the key.
          default: returned, unchecked, when the key is missing.
          positive: refuse a value <= 0.
          nonzero: refuse 0.
        """
        if key not in self.value:
            return default
        return number(self.value[key], f"{join_path(self.path, key)}", positive=positive, nonzero=nonzero)

    @overload
    def integer(self, key: str, default: int, minimum: int) -> int: ...
    @overload
    def integer(self, key: str, default: None, minimum: int) -> int | None: ...

    def integer(self, key: str, default: int | None, minimum: int) -> int | None:
        """The integer at ``key`` (a float with an integer value is taken), or ``default`` when the key is missing.

        Args:
          key: the key.
          default: returned, unchecked, when the key is missing.
          minimum: the smallest value accepted.
        """
        if key not in self.value:
            return default
        value = self.value[key]
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise SpecError(f"{join_path(self.path, key)}: expected an integer, got {kind_of(value)}")
        if value < minimum:
            raise SpecError(f"{join_path(self.path, key)}: must be at least {minimum}, got {value}")
        return value

    def string(self, key: str, default: str, choices: tuple[str, ...] | None = None) -> str:
        """The string at ``key``, or ``default`` when the key is missing.

        Args:
          key: the key.
          default: returned, unchecked, when the key is missing.
          choices: the values accepted (the nearest suggested for another), or None for any.
        """
        if key not in self.value:
            return default
        value = self.value[key]
        if not isinstance(value, str):
            raise SpecError(f"{join_path(self.path, key)}: expected a string, got {kind_of(value)}")
        if choices is not None and value not in choices:
            near = difflib.get_close_matches(value, choices, n=1)
            hint = f" (did you mean '{near[0]}'?)" if near else ""
            raise SpecError(f"{join_path(self.path, key)}: must be one of {', '.join(choices)}, got '{value}'{hint}")
        return value

    def numbers(self, key: str, length: int | None = None, min_length: int = 1) -> tuple[float, ...]:
        """The list of finite numbers at ``key`` as a tuple of floats (``numbers``); the key is required.

        Args:
          key: the key.
          length: the exact length required, or None.
          min_length: the least length accepted.
        """
        if key not in self.value:
            raise SpecError(f"{join_path(self.path, key)}: missing; give a list of numbers")
        return numbers(self.value[key], f"{join_path(self.path, key)}", length, min_length)

    def require(self, key: str, what: str) -> Any:
        """The raw value at ``key``; when missing, SpecError ending with ``what`` (the fix)."""
        if key not in self.value:
            raise SpecError(f"{join_path(self.path, key)}: missing; {what}")
        return self.value[key]


def join_path(path: str, key: str) -> str:
    """``path.key``, or ``key`` alone when ``path`` is empty (the top level)."""
    return f"{path}.{key}" if path else key


def kind_of(value: Any) -> str:
    """What a decoded JSON value is, for a message: ``"a boolean (true)"``, ``"null"``, ``"a number (3)"``,
    ``"a string ('x')"``, ``"a list"`` or ``"an object"``."""
    if isinstance(value, bool):
        return f"a boolean ({json.dumps(value)})"
    if value is None:
        return "null"
    if isinstance(value, (int, float)):
        return f"a number ({value!r})"
    if isinstance(value, str):
        return f"a string ({value!r})"
    if isinstance(value, list):
        return "a list"
    return "an object"


def number(value: Any, path: str, *, positive=False, nonzero=False) -> float:
    """``value`` as a float: a JSON number (not a boolean) that is finite.

    Args:
      value: the decoded JSON value.
      path: the field the SpecError names.
      positive: refuse a value <= 0.
      nonzero: refuse 0.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"{path}: expected a number, got {kind_of(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise SpecError(f"{path}: must be a finite number, got {value}")
    if positive and value <= 0:
        raise SpecError(f"{path}: must be positive, got {value:g}")
    if nonzero and value == 0:
        raise SpecError(f"{path}: must be non-zero")
    return value


def numbers(value: Any, path: str, length: int | None = None, min_length: int = 1) -> tuple[float, ...]:
    """``value`` as a tuple of floats: a JSON list of finite numbers (each checked by ``number``).

    Args:
      value: the decoded JSON value.
      path: the field the SpecError names (``path[i]`` for an entry).
      length: the exact length required, or None.
      min_length: the least length accepted.
    """
    if not isinstance(value, list):
        raise SpecError(f"{path}: expected a list of numbers, got {kind_of(value)}")
    if length is not None and len(value) != length:
        raise SpecError(f"{path}: expected exactly {length} numbers, got {len(value)}")
    if len(value) < min_length:
        raise SpecError(f"{path}: expected at least {min_length} numbers, got {len(value)}")
    return tuple(number(v, f"{path}[{i}]") for i, v in enumerate(value))


# ---------------------------------------------------------------------------------------


class _Pairs(dict):
    """A JSON object that remembers the keys given more than once (json's object_pairs_hook)."""

    duplicates: tuple[str, ...] = ()


def object_pairs(pairs: list[tuple[str, Any]]) -> dict:
    """json's ``object_pairs_hook``: the object as a dict whose ``duplicates`` attribute names the
    keys ``pairs`` gives more than once (the last value kept, as json does)."""
    out = _Pairs()
    dup = []
    for k, v in pairs:
        if k in out:
            dup.append(k)
        out[k] = v
    out.duplicates = tuple(dup)
    return out


def parse_int(text: str) -> int:
    """json's ``parse_int``: the integer literal ``text``; SpecError beyond ``limits.MAX_INT_DIGITS`` digits."""
    if len(text.lstrip("-")) > limits.MAX_INT_DIGITS:
        raise SpecError(f"an integer of {len(text.lstrip('-'))} digits; numbers here have at most {limits.MAX_INT_DIGITS}")
    return int(text)


_TOKENS = re.compile(r'"(?:[^"\\]++|\\.)*+"|["\[\]{}]', re.DOTALL)
"""A whole string (possessive: never backtracks), a lone quote (a string left open), or a bracket."""


def _depth(text: str) -> int:
    """The deepest nesting of JSON arrays and objects in ``text`` (strings skipped), in one
    linear pass that stops at a string left open (json.loads stops there too). Searching for
    whole strings everywhere was quadratic: each escaped quote of an unterminated string
    restarted a search to the end of the file (80 KB took a minute)."""
    depth = deepest = 0
    for m in _TOKENS.finditer(text):
        c = m.group()
        if c[0] == '"':
            if len(c) == 1:  # unterminated
                break
        elif c in "[{":
            depth += 1
            deepest = max(deepest, depth)
        else:
            depth -= 1
    return deepest


def _first_duplicate(value: Any, path: str = "") -> str | None:
    if isinstance(value, dict):
        for k in getattr(value, "duplicates", ()):
            return join_path(path, k)
        for k, v in value.items():
            found = _first_duplicate(v, join_path(path, k))
            if found:
                return found
    elif isinstance(value, list):
        for i, v in enumerate(value):
            found = _first_duplicate(v, f"{path}[{i}]")
            if found:
                return found
    return None


def read_json_file(path: str | Path, what: str, example: str) -> tuple[str, Any]:
    """Read a JSON input file: (its text, the decoded value). Every failure is one line naming
    the file: missing, not a regular file, larger than limits.MAX_FILE_BYTES, not UTF-8, not
    JSON, nested deeper than limits.MAX_JSON_DEPTH, an integer literal longer than
    limits.MAX_INT_DIGITS digits, or a key given twice in one object (JSON would silently
    keep the last; the message names the key's path)."""
    path = Path(path)
    if not path.exists():
        raise SpecError(f"{path}: no such {what} (give the path to a .json {what}, e.g. {example})")
    if not path.is_file():
        raise SpecError(f"{path}: not a regular file; give the path to a .json {what}")
    try:
        size = path.stat().st_size
        if size > limits.MAX_FILE_BYTES:
            raise SpecError(f"{path}: {size} bytes; a {what} is at most {limits.MAX_FILE_BYTES} bytes")
        data = path.read_bytes()[: limits.MAX_FILE_BYTES + 1]
    except OSError as err:
        raise SpecError(f"{path}: cannot read the file ({err.strerror})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise SpecError(f"{path}: not UTF-8 text (byte {err.start}); save the file as UTF-8") from None
    deepest = _depth(text)
    if deepest > limits.MAX_JSON_DEPTH:
        raise SpecError(f"{path}: JSON nested {deepest} levels deep; a {what} nests at most {limits.MAX_JSON_DEPTH}")
    try:
        raw = json.loads(text, object_pairs_hook=object_pairs, parse_int=parse_int)
    except json.JSONDecodeError as err:
        raise SpecError(f"{path}: invalid JSON at line {err.lineno}, column {err.colno}: {err.msg}") from None
    except SpecError as err:
        raise SpecError(f"{path}: {err}") from None
    except (RecursionError, ValueError) as err:  # belt and braces: the checks above should catch these
        raise SpecError(f"{path}: cannot decode the JSON ({type(err).__name__})") from None
    dup = _first_duplicate(raw)
    if dup:
        raise SpecError(f"{dup}: given twice in {path}; JSON keeps only the last one, so remove one of them")
    return text, raw




def decode(text: str) -> Any:
    """Decode the text of a file ``read_json_file`` accepted (the same hooks)."""
    return json.loads(text, object_pairs_hook=object_pairs, parse_int=parse_int)
