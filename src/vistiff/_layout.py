"""Named fields of flat float64 arrays (the controller's state, the per-step meter), declared once.

The compiled tick keeps its state in a few preallocated float64 arrays, because numba
passes arrays for free while Python objects cost a boxing round trip at every call. A
:class:`Layout` declares the fields of one such array by name, size and unit; the
offsets follow from the declaration order, so adding a field never means renumbering
the others by hand, and ``tests/test_control_layout.py`` checks the result.

Compiled code reads scalar fields at :attr:`Layout.at` (a named tuple of ints) and
vector fields with ``field(array, layout.spans.name)`` (named (start, stop) pairs);
numba freezes both into the machine code as constants, so a named field costs exactly
what a literal offset did. Python code gets named views with :meth:`Layout.views`.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Sequence
from typing import Any

import numpy as np
from numba import njit


class Layout:
    """The fields of one flat array: name, number of entries, meaning and unit.

    Parameters
    ----------
    name : str
        What the array holds (for messages and the generated tuple types).
    fields : sequence of (str, int, str)
        ``(name, size, description with unit)`` in storage order; names are valid
        Python identifiers and unique, sizes ≥ 1.
    """

    def __init__(self, name: str, fields: Sequence[tuple[str, int, str]]) -> None:
        names = [f[0] for f in fields]
        if len(set(names)) != len(names):
            raise ValueError(f"{name}: field names must be unique, got {names}")
        bad = [f for f in fields if not (isinstance(f[1], int) and f[1] >= 1)]
        if bad:
            raise ValueError(f"{name}: field sizes must be positive ints, got {bad}")
        self.name = name
        self.sizes = {f[0]: f[1] for f in fields}
        self.descriptions = {f[0]: f[2] for f in fields}
        starts = np.concatenate(([0], np.cumsum([f[1] for f in fields])))
        tuple_type = namedtuple(f"{name.title().replace(' ', '')}Offsets", names)
        #: Start offset of every field (a named tuple of ints).
        self.at: Any = tuple_type(*(int(s) for s in starts[:-1]))
        #: (start, stop) of every field (a named tuple of int pairs).
        self.spans: Any = tuple_type(*((int(a), int(b)) for a, b in zip(starts[:-1], starts[1:],
                                                                          strict=True)))
        #: Total number of entries.
        self.size = int(starts[-1])
        self._views_type = namedtuple(f"{name.title().replace(' ', '')}Views", names)

    def span(self, name: str) -> slice:
        """The slice of field ``name`` in the flat array."""
        return slice(*getattr(self.spans, name))

    def views(self, array: np.ndarray) -> Any:
        """Named views into ``array`` (shape (size,), or (size, …) for stacked matrices).

        Size-1 fields of a 1-D array are views of length 1, so writes go through.
        """
        if array.shape[0] != self.size:
            raise ValueError(f"{self.name}: array has {array.shape[0]} entries, layout "
                             f"declares {self.size}")
        if array.ndim > 1:
            return self._views_type(*(array[getattr(self.at, n)] for n in self.sizes))
        return self._views_type(*(array[self.span(n)] for n in self.sizes))

    def describe(self) -> str:
        """One line per field: offset, size, name and description (for docs and debugging)."""
        return "\n".join(f"{getattr(self.at, n):4d} {self.sizes[n]:3d} {n:<14} "
                         f"{self.descriptions[n]}" for n in self.sizes)


@njit(cache=True, inline="always")
def field(array: np.ndarray, span: tuple[int, int]) -> np.ndarray:
    """The view ``array[start:stop]`` of a field's ``span`` (compiled; no copy)."""
    return array[span[0]:span[1]]
