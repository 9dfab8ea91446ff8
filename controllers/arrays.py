"""Index helpers for the per-cycle writes into model vectors."""

from __future__ import annotations

import numpy as np


def contiguous_index(indices: list[int]) -> slice | np.ndarray:
    """A slice where ``indices`` are contiguous and ascending (indexing then gives a view, and
    writing through it is cheaper), else the index array."""
    if indices and indices == list(range(indices[0], indices[0] + len(indices))):
        return slice(indices[0], indices[0] + len(indices))
    return np.array(indices, dtype=np.intp)
