"""Records by name, and live views of them: the one place the facts of each law and friction model
live (`pidrobust.control.records`, `pidrobust.plant.friction`), and the tables every other module
reads (the gain schema, the kernel's slots, the export notes) as views that follow additions.

A view is computed from the records when they change (a version counter), not on each read: the
batch setup reads the kernel's slot tables once per row.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence

from pidrobust.exceptions import ParameterError

__all__ = ["Names", "Records", "Table"]


class Records(Mapping):
    """name -> record (any object with a ``name``), in the order of `add`.

    Args:
        what: what a record is, for messages ("control law", "friction model").
    """

    def __init__(self, what: str):
        self.what = what
        self._items: dict[str, object] = {}
        self.version = 0

    def add(self, record, check: Callable | None = None):
        """Register ``record`` under its name (``check(record, records)`` first, when given); returns it.

        Raises:
            ParameterError: the name is taken (`remove` it first)."""
        name = record.name
        if name in self._items:
            raise ParameterError(f"a {self.what} named {name!r} exists already; remove it first")
        if check is not None:
            check(record, self)
        self._items[name] = record
        self.version += 1
        return record

    def remove(self, name: str):
        """Unregister ``name``; returns its record (a test's toy law leaves the table as it found it)."""
        record = self[name]
        del self._items[name]
        self.version += 1
        return record

    def __getitem__(self, name: str):
        try:
            return self._items[name]
        except KeyError:
            raise KeyError(name) from None

    def __iter__(self) -> Iterator[str]:
        return iter(tuple(self._items))

    def __len__(self) -> int:
        return len(self._items)

    def names(self, keep: Callable | None = None) -> Names:
        """A live tuple of the names (of the records ``keep(record)`` is true for)."""
        return Names(self, lambda: tuple(n for n, r in self._items.items() if keep is None or keep(r)))

    def sequence(self, build: Callable[[Records], tuple]) -> Names:
        """A live tuple ``build(self)`` (worked out again after each change)."""
        return Names(self, lambda: build(self))

    def table(self, build: Callable[[Records], dict]) -> Table:
        """A live mapping ``build(self)`` (worked out again after each change)."""
        return Table(self, lambda: build(self))


class _View:
    def __init__(self, records: Records, build: Callable):
        self._records, self._build, self._version, self._value = records, build, -1, None

    def _current(self):
        if self._version != self._records.version:
            self._value, self._version = self._build(), self._records.version
        return self._value

    def __repr__(self) -> str:
        return repr(self._current())


class Names(_View, Sequence):
    """A tuple of names that follows its records (``in``, iteration, indexing, ``==`` with a tuple)."""

    def __getitem__(self, i):
        return self._current()[i]

    def __len__(self) -> int:
        return len(self._current())

    def __eq__(self, other) -> bool:
        return isinstance(other, Sequence) and tuple(self) == tuple(other)

    __hash__ = None

    def __add__(self, other) -> tuple:
        return self._current() + tuple(other)

    def __radd__(self, other) -> tuple:
        return tuple(other) + self._current()


class Table(_View, Mapping):
    """A dict that follows its records."""

    def __getitem__(self, key):
        return self._current()[key]

    def __iter__(self):
        return iter(self._current())

    def __len__(self) -> int:
        return len(self._current())
