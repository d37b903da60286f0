"""A bounded, thread-safe LRU map keyed on content, for built artefacts that are expensive to
make and immutable once made (CasADi integrators, network exports, elimination plans).

The keys are tuples of hashable *content* (sympy expressions as ``srepr`` digests, graphs as
their edge tuples, options as numbers), never object identities, so an equal model built
again hits the cache and a changed model, option or grid misses it. Each cache is a
module-level constant of fixed size; nothing reads configuration.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any

__all__ = ["ContentLRU", "derived"]


def derived(obj: object, name: str, deps: tuple, make: Callable[[], Any]) -> Any:
    """``make()``, kept in ``obj.__dict__[name]`` for the very objects ``deps`` it was computed
    from (compared by identity, a few comparisons): a source replaced behind a frozen
    dataclass's back (a private ``object.__setattr__`` on the object or on one of its parts)
    recomputes the value instead of serving the one made from the old source.

    Examples
    --------
    >>> class Box:
    ...     pass
    >>> b = Box()
    >>> b.x = (1, 2)
    >>> derived(b, "_total", (b.x,), lambda: sum(b.x))
    3
    >>> b.x = (5, 5)
    >>> derived(b, "_total", (b.x,), lambda: sum(b.x))
    10
    """
    d = obj.__dict__
    hit = d.get(name)
    if (
        hit is not None
        and len(hit[0]) == len(deps)
        and all(a is b for a, b in zip(hit[0], deps, strict=True))
    ):
        return hit[1]
    value = make()
    d[name] = (deps, value)
    return value


class ContentLRU:
    """At most ``maxsize`` entries; the least recently used one is dropped first.

    Examples
    --------
    >>> c = ContentLRU(2)
    >>> c.get_or_make(("a", 1), lambda: "built a")
    'built a'
    >>> c.get_or_make(("a", 1), lambda: "built again")
    'built a'
    >>> c.builds, c.hits
    (1, 1)
    """

    def __init__(self, maxsize: int) -> None:
        if not isinstance(maxsize, int) or maxsize < 1:
            raise ValueError(f"maxsize must be a positive integer, found {maxsize!r}")
        self.maxsize = maxsize
        self._data: OrderedDict[Hashable, Any] = OrderedDict()
        self._lock = threading.Lock()
        self.builds = 0
        self.hits = 0

    def get_or_make(self, key: Hashable, make: Callable[[], Any]) -> Any:
        """The entry for ``key``, made by ``make()`` (outside the lock) if it is absent."""
        with self._lock:
            if key in self._data:
                self._data.move_to_end(key)
                self.hits += 1
                return self._data[key]
        value = make()
        with self._lock:
            self._data[key] = value
            self._data.move_to_end(key)
            self.builds += 1
            while len(self._data) > self.maxsize:
                self._data.popitem(last=False)
        return value

    def discard(self, key: Hashable) -> None:
        """Forget ``key`` (when its entry is found to be no longer valid)."""
        with self._lock:
            self._data.pop(key, None)

    def clear(self) -> None:
        with self._lock:
            self._data.clear()

    def __len__(self) -> int:
        return len(self._data)
