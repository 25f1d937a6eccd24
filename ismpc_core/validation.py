"""Input checks shared by the controllers: a value as a finite vector, or None."""

import numpy as np


def finite_vector(value, size: int) -> np.ndarray | None:
    """`value` as a float array of shape (size,) when it is one with finite entries, else None."""
    try:
        array = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return None
    # (the array's own `all`: np.all's dispatch costs as much as the test, many times a cycle)
    if array.shape != (size,) or not np.isfinite(array).all():
        return None
    return array
