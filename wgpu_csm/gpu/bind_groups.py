"""BindGroupCache: bind groups keyed by the identity of the GPU objects they bind.

Keyed by the objects themselves, held here, not by their ``id()``: a freed object's id can be reused by the next
one, and a bind group of the old buffers would then be drawn with. Nothing per frame creates a bind group unless
what it binds changed (a resize, a new scene, a new shadow map).
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["BindGroupCache"]


class BindGroupCache:
    """The last few bind groups made, each with the tuple of objects it was made from."""

    def __init__(self, capacity: int = 4) -> None:
        self.capacity = capacity
        self._entries: list[tuple[tuple, object]] = []

    def get(self, key: tuple, make: Callable[[], object]):
        """The bind group made for ``key`` (compared item by item with ``is``), made now if none is kept."""
        for i, (k, group) in enumerate(self._entries):
            if len(k) == len(key) and all(a is b for a, b in zip(k, key, strict=True)):
                if i:
                    self._entries.insert(0, self._entries.pop(i))
                return group
        group = make()
        self._entries.insert(0, (key, group))
        del self._entries[self.capacity:]
        return group

    def clear(self) -> None:
        self._entries.clear()
