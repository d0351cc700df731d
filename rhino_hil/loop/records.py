"""Frozen records that cross a process boundary, and their plain-data (JSON) form.

Every snapshot a client reads (:class:`rhino_hil.loop.contract.Snapshot` and what handlers put in
it) is a frozen, slotted dataclass deriving from :class:`Record`: picklable (it crosses the
shared-memory slot pickled), tuples rather than lists or arrays, units in the field names.
:meth:`Record.to_dict` gives the plain form for JSON output (enums as their values, tuples as
lists, nested records as dicts); :meth:`Record.from_dict` reads it back, checking each field
against its annotation, so a recording on disk (the pendant's screenshot tests replay some)
comes back as the same typed object.
"""

from __future__ import annotations

import dataclasses
import enum
import operator
import sys
import types
import typing
from collections.abc import Callable
from typing import Any, Self, TypeVar, Union, get_args, get_origin, get_type_hints

__all__ = ["Record", "from_plain", "to_plain"]

T = TypeVar("T")


def to_plain(value: Any) -> Any:
    """``value`` as plain data: records and mappings as dicts, tuples as lists, enums as their values
    (an IntEnum, such as a device state, as its name)."""
    if isinstance(value, Record):
        return value.to_dict()
    if isinstance(value, enum.IntEnum):
        return value.name  # a device state reads better as ENABLED than as 2
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, tuple | list):
        return [to_plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): to_plain(v) for k, v in value.items()}
    return value


def _float(value: Any) -> float:
    if isinstance(value, str) and value.lower() in ("inf", "-inf", "nan", "infinity", "-infinity"):
        return float(value)  # JSON has no inf/nan: recordings write them as strings
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(f"expected a number, got {value!r}")
    return float(value)


def from_plain(tp: Any, value: Any) -> Any:
    """Rebuild a value of annotation ``tp`` from its :func:`to_plain` form.

    Raises
    ------
    TypeError
        When ``value`` does not fit ``tp`` (the message names the field path).
    """
    origin = get_origin(tp)
    if origin in (Union, types.UnionType):
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return from_plain(arg, value)
            except (TypeError, ValueError) as exc:
                errors.append(str(exc))
        raise TypeError(f"{value!r} fits none of {tp}: {'; '.join(errors)}")
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, list | tuple):
            raise TypeError(f"expected a sequence for {tp}, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(from_plain(args[0], v) for v in value)
        if len(args) != len(value):
            raise TypeError(f"expected {len(args)} items for {tp}, got {len(value)}")
        return tuple(from_plain(a, v) for a, v in zip(args, value, strict=True))
    if origin is dict:
        key_tp, val_tp = get_args(tp)
        if not isinstance(value, dict):
            raise TypeError(f"expected a mapping for {tp}, got {value!r}")
        return {from_plain(key_tp, k): from_plain(val_tp, v) for k, v in value.items()}
    if tp is Any or tp is object:
        return value
    if isinstance(tp, type) and issubclass(tp, Record):
        return tp.from_dict(value)
    if isinstance(tp, type) and issubclass(tp, enum.IntEnum) and isinstance(value, str):
        try:
            return tp[value]
        except KeyError:
            raise ValueError(f"{value!r} is not a {tp.__name__}") from None
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return tp(value)
    if tp is float:
        return _float(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise TypeError(f"expected a bool, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise TypeError(f"expected an int, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise TypeError(f"expected a string, got {value!r}")
        return value
    raise TypeError(f"cannot rebuild a {tp!r} from plain data")


def _hints(cls: type) -> dict[str, Any]:
    module = sys.modules.get(cls.__module__)
    namespace = dict(vars(module)) if module is not None else {}
    namespace.setdefault("typing", typing)
    return get_type_hints(cls, globalns=namespace)


_GETTERS: dict[type, Callable[[Any], tuple[Any, ...]]] = {}


def _getter(cls: type) -> Callable[[Any], tuple[Any, ...]]:
    """A C-speed ``record -> tuple of its field values`` for ``cls``."""
    names = [f.name for f in dataclasses.fields(cls)]
    get = operator.attrgetter(*names)
    if len(names) == 1:
        return lambda record: (get(record),)
    return get


class Record:
    """Base of the frozen snapshot records: plain-data conversion both ways (see the module)."""

    __slots__ = ()

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        # ``cls(*fields)``: several times faster to pickle and unpickle than the per-field
        # __getstate__/__setstate__ that dataclass(slots=True, frozen=True) adds, and the loop
        # pickles a snapshot of a dozen records 30 times a second.
        cls = type(self)
        getter = _GETTERS.get(cls)
        if getter is None:
            getter = _GETTERS[cls] = _getter(cls)
        return cls, getter(self)

    def to_dict(self) -> dict[str, Any]:
        """The record as plain data for JSON (enums as values, tuples as lists, nested records as dicts)."""
        return {f.name: to_plain(getattr(self, f.name)) for f in dataclasses.fields(self)}  # type: ignore[arg-type]

    @classmethod
    def from_dict(cls, data: Any) -> Self:
        """Rebuild the record from :meth:`to_dict`'s form; every field is checked against its annotation.

        Raises
        ------
        TypeError
            A missing, unknown or mistyped field (the message names it).
        """
        if not isinstance(data, dict):
            raise TypeError(f"{cls.__name__}: expected a mapping, got {type(data).__name__}")
        hints = _hints(cls)
        fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(data) - set(fields))
        if unknown:
            raise TypeError(f"{cls.__name__}: unknown fields {unknown}")
        kwargs: dict[str, Any] = {}
        for name, f in fields.items():
            if name not in data:
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                    raise TypeError(f"{cls.__name__}: missing field {name!r}")
                continue
            try:
                kwargs[name] = from_plain(hints[name], data[name])
            except (TypeError, ValueError) as exc:
                raise TypeError(f"{cls.__name__}.{name}: {exc}") from exc
        return cls(**kwargs)

