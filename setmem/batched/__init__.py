"""Batched ellipsoids: ``K`` independent sets of one dimension, operated on together.

:class:`EllipsoidArray` stacks centres ``(K, n)`` and shapes ``(K, n, n)`` and applies the
closed-form operations of :mod:`setmem` (``method="volume"`` or ``"trace"``) to every member
at once: Minkowski sums, intersections, measurement updates, predictions and whole filter
steps, plus membership, volume and Euclidean projection.  Each result is the single-set
result to rounding (the sum's determinant-optimal parameter is found to full precision, see
:mod:`setmem.batched._sum`) and guarded the same way.
"""

from ._array import EllipsoidArray

__all__ = ["EllipsoidArray"]
