"""Typed, frozen records that write themselves to JSON and read themselves back.

A record is a frozen dataclass deriving from ``Record``. Its fields' type hints are its
contract, and three things follow from them alone:

* ``as_dict()``: the JSON-ready dict (nested records as dicts, tuples as lists; a field left
  ``ABSENT`` is not written);
* ``from_dict(data, where)``: the record read back from decoded JSON, every value checked
  against its type; a value that does not fit, a missing required key or an unknown key is one
  ``RecordError`` naming its path (``metrics.json: mujoco.impacts[3].velocity_error: expected
  a number, got a string``). ``from_dict(x).as_dict() == x`` for every ``x`` it accepts;
* ``schema()``: the record's JSON Schema (draft 2020-12).

Types understood: ``float`` (any JSON number, kept as written), ``int``, ``str``, ``bool``,
``Any`` (any JSON value), ``None`` in a union (JSON null), ``tuple[X, ...]`` (a JSON array of
X, held as a tuple), ``dict[str, X]`` (a JSON object of X by any key), a ``Record`` subclass
(a nested object), and unions of these. A field whose default is ``ABSENT`` may be missing:
folders written by earlier versions, and keys a run writes only in some cases. Each field's
``doc(...)`` metadata holds its unit and meaning (docs/metrics.md is tested against them).

Only the standard library: every layer can read a record.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, ClassVar, get_args, get_origin, get_type_hints

from ..errors import SpecError

__all__ = ["ABSENT", "Record", "RecordError", "doc", "given", "json_type_name"]


class _Absent:
    """The value of a field the JSON did not have (not written back)."""

    _instance: ClassVar[_Absent | None] = None

    def __new__(cls) -> _Absent:
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "ABSENT"

    def __bool__(self) -> bool:
        return False


ABSENT: Any = _Absent()
"""A field the folder does not have (the key is missing from its JSON)."""


def given(value: Any, default: Any = None) -> Any:
    """``value``, or ``default`` where it is ``ABSENT`` (a key the folder does not have)."""
    return default if value is ABSENT else value


class RecordError(SpecError):
    """A JSON document that does not fit its record: one line naming the path."""


def doc(text: str = "", unit: str = "", *, default: Any = dataclasses.MISSING, optional: bool = False) -> Any:
    """A record field with its unit and meaning; ``optional``: the key may be missing (``ABSENT``).

    Args:
      text: what it is, one line.
      unit: its SI unit ("s", "rad/s", "-" for a ratio), or "" where it has none.
      default: the field's default (a required field has none).
      optional: the key may be missing (its default is then ``ABSENT``).
    """
    meta = {"doc": text, "unit": unit}
    if optional:
        return dataclasses.field(default=ABSENT, metadata=meta)
    if default is not dataclasses.MISSING:
        return dataclasses.field(default=default, metadata=meta)
    return dataclasses.field(metadata=meta)


def json_type_name(value: Any) -> str:
    """What a decoded JSON value is, for a message ("a string", "null", "an object")."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true or false"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__


def _is_record(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, Record)


def _union_args(tp: Any) -> tuple[Any, ...] | None:
    if get_origin(tp) in (typing.Union, types.UnionType):
        return get_args(tp)
    return None


def _describe(tp: Any) -> str:
    if tp is Any:
        return "any value"
    if (args := _union_args(tp)) is not None:
        return " or ".join(_describe(a) for a in args)
    if tp is type(None):
        return "null"
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is str:
        return "a string"
    if tp is bool:
        return "true or false"
    if get_origin(tp) is tuple:
        return "an array"
    if get_origin(tp) is dict or _is_record(tp):
        return "an object"
    return str(tp)


def _read(tp: Any, value: Any, path: str, where: str) -> Any:
    """``value`` read as type ``tp`` (RecordError naming ``path`` if it does not fit)."""
    if tp is Any:
        return value
    if (args := _union_args(tp)) is not None:
        errors: list[tuple[int, RecordError]] = []
        for a in args:
            try:
                return _read(a, value, path, where)
            except RecordError as err:
                if _is_record(a) and isinstance(value, dict):  # how well the object's keys match this record's
                    errors.append((len(set(value) & set(a.keys())), err))
        if errors:  # an object none of the records read: the error of the one it most resembles
            raise max(errors, key=lambda e: e[0])[1]
        raise RecordError(f"{where}{path}: expected {_describe(tp)}, got {json_type_name(value)}")
    if tp is type(None):
        if value is None:
            return None
    elif tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return value
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif tp is str or tp is bool:
        if isinstance(value, tp):
            return value
    elif get_origin(tp) is tuple:
        if isinstance(value, list):
            (item, *rest) = get_args(tp)
            if rest and rest != [Ellipsis]:  # a fixed-length tuple[X, Y]
                items = get_args(tp)
                if len(value) != len(items):
                    raise RecordError(f"{where}{path}: expected an array of {len(items)}, got {len(value)} items")
                return tuple(_read(t, v, f"{path}[{i}]", where) for i, (t, v) in enumerate(zip(items, value)))
            return tuple(_read(item, v, f"{path}[{i}]", where) for i, v in enumerate(value))
    elif get_origin(tp) is dict:
        if isinstance(value, dict):
            _, item = get_args(tp)
            return {k: _read(item, v, f"{path}.{k}", where) for k, v in value.items()}
    elif _is_record(tp):
        if isinstance(value, dict):
            return tp.from_dict(value, where, path)
    else:
        raise TypeError(f"record type {tp!r} is not one records understand")
    raise RecordError(f"{where}{path}: expected {_describe(tp)}, got {json_type_name(value)}")


def _write(value: Any) -> Any:
    if isinstance(value, Record):
        return value.as_dict()
    if isinstance(value, tuple):
        return [_write(v) for v in value]
    if isinstance(value, dict):
        return {k: _write(v) for k, v in value.items()}
    return value


def _schema(tp: Any) -> dict:
    if tp is Any:
        return {}
    if (args := _union_args(tp)) is not None:
        return {"anyOf": [_schema(a) for a in args]}
    if tp is type(None):
        return {"type": "null"}
    if tp is float:
        return {"type": "number"}
    if tp is int:
        return {"type": "integer"}
    if tp is str:
        return {"type": "string"}
    if tp is bool:
        return {"type": "boolean"}
    if get_origin(tp) is tuple:
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return {"type": "array", "items": _schema(args[0])}
        return {"type": "array", "prefixItems": [_schema(a) for a in args], "minItems": len(args), "maxItems": len(args)}
    if get_origin(tp) is dict:
        return {"type": "object", "additionalProperties": _schema(get_args(tp)[1])}
    if _is_record(tp):
        return {"$ref": f"#/$defs/{tp.__name__}"}
    raise TypeError(f"record type {tp!r} is not one records understand")


class Record:
    """Base of the typed records (see the module docstring); subclasses are frozen dataclasses."""

    @classmethod
    def hints(cls) -> dict[str, Any]:
        """Each field's type, resolved."""
        return {f.name: t for f, t in zip(dataclasses.fields(cls), _hints(cls))}  # type: ignore[arg-type]

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The JSON keys the record has, in its order."""
        return tuple(f.name for f in dataclasses.fields(cls))  # type: ignore[arg-type]

    @classmethod
    def from_dict(cls, data: Any, where: str = "", path: str = "") -> Any:
        """The record read from decoded JSON (see the module docstring).

        Args:
          data: the decoded JSON object.
          where: the document, for the messages ("metrics.json: ").
          path: this record's path in it ("mujoco.summary").
        Raises:
          RecordError: a value does not fit its type, a required key is missing, or a key is unknown.
        """
        if not isinstance(data, dict):
            raise RecordError(f"{where}{path or 'the top level'}: expected an object, got {json_type_name(data)}")
        hints = cls.hints()
        unknown = [k for k in data if k not in hints]
        if unknown:
            at = f"{path}.{unknown[0]}" if path else unknown[0]
            raise RecordError(f"{where}{at}: a key {cls.__name__} does not have (one of {', '.join(hints)})")
        values = {}
        for f in dataclasses.fields(cls):  # type: ignore[arg-type]
            at = f"{path}.{f.name}" if path else f.name
            if f.name not in data:
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                    raise RecordError(f"{where}{at}: missing")
                continue
            values[f.name] = _read(hints[f.name], data[f.name], at, where)
        return cls(**values)

    def as_dict(self) -> dict:
        """The record as JSON-ready data; ``ABSENT`` fields are not written."""
        return {f.name: _write(getattr(self, f.name)) for f in dataclasses.fields(self)  # type: ignore[arg-type]
                if getattr(self, f.name) is not ABSENT}

    @classmethod
    def schema(cls) -> dict:
        """The record's JSON Schema as a ``$defs`` entry: an object of its keys, none other."""
        hints = cls.hints()
        props = {}
        for f in dataclasses.fields(cls):  # type: ignore[arg-type]
            s = _schema(hints[f.name])
            text = f.metadata.get("doc", "")
            unit = f.metadata.get("unit", "")
            if text or unit:
                s = {**s, "description": f"{text} [{unit}]" if unit and unit != "-" else text}
            props[f.name] = s
        required = [f.name for f in dataclasses.fields(cls)  # type: ignore[arg-type]
                    if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
        out: dict = {"type": "object", "additionalProperties": False, "properties": props}
        if required:
            out["required"] = required
        if cls.__doc__:
            out["description"] = " ".join(cls.__doc__.split())
        return out

    @classmethod
    def nested(cls) -> list[type[Record]]:
        """Every record type reachable from this one's fields, this one first."""
        seen: list[type[Record]] = []

        def visit(tp: Any) -> None:
            if _is_record(tp):
                if tp not in seen:
                    seen.append(tp)
                    for t in tp.hints().values():
                        visit(t)
            for a in get_args(tp):
                visit(a)

        visit(cls)
        return seen


def _hints(cls: type) -> list[Any]:
    hints = get_type_hints(cls)
    return [hints[f.name] for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
