"""An immutable, hashable, picklable mapping for the fields of frozen dataclasses (descriptions, options, results)."""
from __future__ import annotations

from collections.abc import Mapping


class FrozenMap(Mapping):
    """A read-only mapping that pickles, compares and hashes by content, keeping insertion order.

    ``types.MappingProxyType`` cannot be pickled, so descriptions holding one
    could not travel to a worker process; this one can.
    """

    __slots__ = ("_data", "_hash")

    def __init__(self, items=()):
        object.__setattr__(self, "_data", dict(items))
        object.__setattr__(self, "_hash", None)

    def __getitem__(self, key):
        return self._data[key]

    def __iter__(self):
        return iter(self._data)

    def __len__(self):
        return len(self._data)

    def __repr__(self):
        return f"FrozenMap({self._data!r})"

    def __hash__(self):
        if self._hash is None:
            object.__setattr__(self, "_hash", hash(tuple((k, _hashable(v)) for k, v in self._data.items())))
        return self._hash

    def __eq__(self, other):
        if isinstance(other, Mapping):
            return dict(self._data) == dict(other)
        return NotImplemented

    def __setattr__(self, name, value):
        raise AttributeError("FrozenMap is read-only")

    def __reduce__(self):
        return (FrozenMap, (tuple(self._data.items()),))


def _hashable(value):
    if isinstance(value, (list, tuple)):
        return tuple(_hashable(v) for v in value)
    if isinstance(value, dict):
        return tuple((k, _hashable(v)) for k, v in value.items())
    try:
        hash(value)
    except TypeError:
        return repr(value)
    return value


def frozen(mapping=None, /, **kwargs) -> FrozenMap:
    """A :class:`FrozenMap` of ``mapping`` (and keyword items)."""
    return FrozenMap({**(dict(mapping) if mapping else {}), **kwargs})
