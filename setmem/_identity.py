"""When the identity image of an ellipsoid is the ellipsoid itself, bit for bit.

:func:`setmem.operations.predict` with ``A`` and ``B`` omitted maps both sets
through the identity (a symmetrised copy) before the Minkowski sum.  For sets
whose copy would hold the very same numbers the copy is skipped, which keeps
the closed-form prediction bit-identical to the general path at a fraction of
its cost.
"""

from __future__ import annotations

import math

from .ellipsoid import Ellipsoid

__all__ = ["identity_images_are_themselves"]

#: ``(x + x) * 0.5 == x`` for every float below this in magnitude (the sum does not overflow)
_HALF_MAX = 8.98846567431158e307


def _plain(E: Ellipsoid) -> bool:
    """``_image(E, True, I)`` would have ``E``'s centre and shape, bit for bit, and a positive diagonal.

    The identity image is a symmetrised copy: the same numbers when the shape is exactly symmetric,
    has no ``-0.0`` (nor does the centre) and no entry whose double overflows.  A positive
    diagonal makes the set a non-point (``np.any(shape)``, a positive trace).
    """
    if E.dim > 3 or not E.shape.flags.c_contiguous:  # the copy keeps a contiguous layout (matmuls)
        return False
    for v in E.center.tolist():
        if v == 0.0 and math.copysign(1.0, v) < 0.0:
            return False
    Q = E.shape.tolist()
    for i, row in enumerate(Q):
        if not row[i] > 0.0:
            return False
        for j, v in enumerate(row):
            if v == 0.0:
                if math.copysign(1.0, v) < 0.0:
                    return False
            elif not (abs(v) < _HALF_MAX and Q[j][i] == v):
                return False
    return True


def identity_images_are_themselves(E: object, W: object) -> bool:
    """Both are plain :class:`Ellipsoid` objects of one dimension whose identity images are themselves."""
    return type(E) is Ellipsoid and type(W) is Ellipsoid and E.dim == W.dim and _plain(E) and _plain(W)
