"""Area and area flux of the cell as sums over the quadrature nodes.

With ``' = d/dT`` along the counter-clockwise cell boundary
``q(T) = a + r n`` (:mod:`pursuit.cell2d.quadrature`):

Area (Green's theorem): ``A = 1/2 \\oint (q - mu) x q' dT``
(:func:`green_area`); equivalently, as a sum of normal-ray strips,
``A = area(E) + \\int (r\\, t^T a' + r^2/2\\, t^T n') dT`` with the tangent
``t = J n`` (:func:`ray_strip_area`, an independent check on the same nodes).

Area flux on the piece owned by pursuer ``i`` (:func:`flux_terms`):

* explicit (paper eq. 6): ``dA/dp_i = \\int (p_i - q)/D_i \\; (n x q') dT``,
  from ``dq/dp_i = n (dr_i/dp_i)^T``, ``dr_i/dp_i = (p_i - q)/D_i`` and
  ``n_cell ds = -J q' dT`` (outward for counter-clockwise traversal);
* implicit (paper eq. 8, ``f_i = dist(q,E) - |q - p_i|``):
  ``dA/dp_i = -\\int w/|n - w| ds``, ``w = (q - p_i)/|q - p_i|``.

Centre flux (:func:`center_flux_explicit`, :func:`center_flux_implicit`):
``dA/dmu = \\oint n_cell ds - \\sum_i dA/dp_i`` (explicit, from
``dq/dmu = I - dq/dp_i``) or ``\\sum_i \\int n/|n - w| ds`` (implicit); by
Lemma 1 both equal ``-\\sum_i dA/dp_i``.
"""

from __future__ import annotations

import numpy as np

from ..cells import FluxMethod
from .quadrature import Nodes, flux_density

__all__ = ["center_flux_explicit", "center_flux_implicit", "flux_terms", "green_area", "ray_strip_area"]


def green_area(nd: Nodes) -> float:
    """``1/2 \\oint (q - mu) x q' dT``."""
    return float(0.5 * np.dot(nd.W, nd.green))


def ray_strip_area(nd: Nodes, area_E: float) -> float:
    """``area(E) + \\int (r t^T a' + r^2/2 t^T n') dT`` (sum of normal-ray strips)."""
    t = 1j * nd.n
    r = nd.r
    integrand = r * (nd.da * np.conj(t)).real + 0.5 * r * r * (nd.dn * np.conj(t)).real
    return float(area_E + np.dot(nd.W, integrand))


def flux_terms(nd: Nodes, method: FluxMethod) -> np.ndarray:
    """Per-node flux integrand of the owner times the weight, complex (m,); sum per owner for the flux."""
    W = nd.W
    if method == "explicit":
        return W * flux_density(nd)
    diff = nd.q - nd.p
    w = diff / np.abs(diff)
    return w * (-W * np.abs(nd.dq) / np.abs(nd.n - w))


def center_flux_explicit(nd: Nodes, explicit_terms: np.ndarray) -> complex:
    """``dA/dmu = \\oint n_cell ds - \\sum_i dA/dp_i``; ``explicit_terms`` from :func:`flux_terms`.

    The closed-curve term vanishes up to quadrature error.
    """
    ring = np.dot(nd.W, -1j * nd.dq)  # n_cell ds = -i dq
    return complex(ring - explicit_terms.sum())


def center_flux_implicit(nd: Nodes) -> complex:
    """``dA/dmu = \\sum_i \\int n/|n - w| ds``."""
    diff = nd.q - nd.p
    w = diff / np.abs(diff)
    return complex(np.dot(nd.W * np.abs(nd.dq) / np.abs(nd.n - w), nd.n))
