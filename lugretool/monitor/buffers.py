"""Arrays that grow at their end, for samples that arrive batch by batch."""

from __future__ import annotations

from typing import Any

import numpy as np


class Growing:
    """A 1-D array (or 2-D, ``width`` columns) that grows at its end.

    The storage doubles when full, so appending n samples in batches costs O(n) copies in all;
    :attr:`values` is a view of the samples held (C-contiguous, rows of a 2-D array too).
    """

    def __init__(self, dtype: Any = np.float64, width: int | None = None, capacity: int = 1024) -> None:
        self.width = width
        shape = (capacity,) if width is None else (capacity, width)
        self._data = np.empty(shape, dtype)
        self.size = 0

    def __len__(self) -> int:
        return self.size

    @property
    def values(self) -> np.ndarray:
        return self._data[: self.size]

    def reserve(self, count: int) -> np.ndarray:
        """Room for ``count`` more samples at the end, returned as a writable view; they count
        as held from now on."""
        need = self.size + count
        if need > self._data.shape[0]:
            capacity = max(need, 2 * self._data.shape[0])
            grown = np.empty((capacity, *self._data.shape[1:]), self._data.dtype)
            grown[: self.size] = self._data[: self.size]
            self._data = grown
        view = self._data[self.size : need]
        self.size = need
        return view

    def extend(self, values: Any) -> None:
        """Append ``values`` (a sequence of samples)."""
        values = np.asarray(values)
        self.reserve(values.shape[0])[...] = values

    @property
    def last(self) -> Any:
        """The last sample held."""
        return self._data[self.size - 1]
