"""Frozen dataclasses <-> plain dicts (and so JSON), driven by the type hints.

One mechanism for every piece of a scenario (parameters, loads, faults,
sensors): ``to_dict`` writes each field, ``from_dict`` reads it back through
the field's annotation and then the class's own validation. Classes that are
members of a union (the load profiles, the faults) carry a ``kind: ClassVar[str]``
tag, written as the ``"kind"`` key, that picks the class when reading.
Python floats go through JSON unchanged (shortest round-trip repr), so a
round trip gives an equal object.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, Literal, Union, get_args, get_origin, get_type_hints

__all__ = ["Serializable", "from_dict", "to_dict"]


class Serializable:
    """Mixin giving a frozen dataclass ``to_dict`` and ``from_dict``."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of this object (``"kind"`` tag included where the class has one)."""
        return to_dict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]):
        """The object ``to_dict`` wrote; unknown keys and invalid values raise ``ValueError``."""
        return from_dict(cls, data)


_PLAIN = frozenset({float, int, str, bool, type(None)})


def to_dict(obj: Any) -> dict[str, Any]:
    """A JSON-ready dict of a dataclass instance (nested dataclasses included)."""
    out: dict[str, Any] = {}
    kind = getattr(type(obj), "kind", None)
    if kind is not None:
        out["kind"] = kind
    for f in dataclasses.fields(obj):
        out[f.name] = _encode(getattr(obj, f.name))
    return out


def _encode(value: Any) -> Any:
    if type(value) in _PLAIN:  # nearly every value: checked first, an episode's info encodes about 300
        return value
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_dict(value)
    if isinstance(value, tuple | list):
        return [_encode(v) for v in value]
    return value


def from_dict(cls: type, data: Any, where: str | None = None) -> Any:
    """Build ``cls`` from ``to_dict`` output; errors name the offending key."""
    where = where or cls.__name__
    if not isinstance(data, dict):
        raise ValueError(f"{where} = {data!r} must be a mapping of field names to values")
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    kind = getattr(cls, "kind", None)
    for key in data:
        if key not in names and not (key == "kind" and kind is not None):
            raise ValueError(f"{where}: unknown key {key!r}; allowed keys: {', '.join(names)}")
    if kind is not None and data.get("kind", kind) != kind:
        raise ValueError(f"{where}.kind = {data['kind']!r} does not match {cls.__name__} (kind {kind!r})")
    hints = get_type_hints(cls)
    kwargs = {k: _decode(hints[k], v, f"{where}.{k}") for k, v in data.items() if k != "kind"}
    return cls(**kwargs)


def _decode(tp: Any, value: Any, where: str) -> Any:
    origin = get_origin(tp)
    if tp is typing.Any:
        return value
    if tp is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        raise ValueError(f"{where} = {value!r} must be a number")
    if tp is int or tp is bool or tp is str:
        if type(value) is not tp:
            raise ValueError(f"{where} = {value!r} must be of type {tp.__name__}")
        return value
    if origin is Literal:
        if value not in get_args(tp):
            raise ValueError(f"{where} = {value!r} must be one of {get_args(tp)}")
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ValueError(f"{where} = {value!r} must be a list")
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_decode(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ValueError(f"{where} = {value!r} must have {len(args)} entries")
        return tuple(_decode(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if origin is Union or origin is types.UnionType:
        return _decode_union(get_args(tp), value, where)
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, where)
    raise TypeError(f"{where}: cannot decode type {tp!r}")  # a programming error, not bad input


def _decode_union(members: tuple, value: Any, where: str) -> Any:
    if value is None:
        if type(None) in members:
            return None
        raise ValueError(f"{where} = None is not allowed")
    tagged = {m.kind: m for m in members if dataclasses.is_dataclass(m) and hasattr(m, "kind")}
    if tagged:
        if not isinstance(value, dict) or value.get("kind") not in tagged:
            got = value.get("kind") if isinstance(value, dict) else value
            raise ValueError(f"{where}.kind = {got!r} must be one of {sorted(tagged)}")
        return from_dict(tagged[value["kind"]], value, where)
    errors = []
    for m in members:
        if m is type(None):
            continue
        try:
            return _decode(m, value, where)
        except ValueError as err:
            errors.append(str(err))
    if len(errors) == 1:
        raise ValueError(errors[0])
    kinds = " or ".join(_describe(m) for m in members if m is not type(None))
    raise ValueError(f"{where} = {value!r} must be {kinds}")


def _describe(tp: Any) -> str:
    """What a value of type ``tp`` is, in words (for the error of a union none of whose members matched)."""
    if get_origin(tp) is Literal:
        return " or ".join(repr(v) for v in get_args(tp))
    if get_origin(tp) is tuple:
        return "a list"
    return {int: "an integer", float: "a number", str: "a string", bool: "true or false"}.get(tp, getattr(
        tp, "__name__", str(tp)))
