"""The 2-D uncertainty-aware safe-reachable cell and its area flux.

The cell of an estimate ``E = E(mu, Sigma)`` against pursuers ``p_1..p_N`` is

.. math::  V_E = \\{q \\mid \\operatorname{dist}(q, E) \\le \\min_i |q - p_i|\\}

(paper eq. 3).  :class:`Cell2D` implements :class:`pursuit.cells.Cell`;
the work is split by idea, each module documenting its own mathematics:

* :mod:`~pursuit.cell2d.boundary`: the boundary of E as one periodic
  counter-clockwise parameter ``T`` (a smooth ellipse or point, or a
  segment), with the frames ``a, a', n, n'`` (closest points of a few
  pursuers: :mod:`~pursuit.cell2d.secular`);
* :mod:`~pursuit.cell2d.rays`: the ray lengths ``r_i`` and their inverses
  ``kappa_i`` of the pursuers along the normal rays ``q = a + r n``;
* :mod:`~pursuit.cell2d.gaps` and :mod:`~pursuit.cell2d.dd`: the ray
  denominators ``D_i`` without cancellation near thin ends (double-double
  arithmetic, used only where the plain ones lost digits) and the shape's
  determinant to an ulp (the minor axis of a very thin estimate);
* :mod:`~pursuit.cell2d.ownership`: the exact boundedness certificate, the
  ownership scan and the brackets of the breakpoints between owners (Hermite
  guess); :mod:`~pursuit.cell2d.roots`: the breakpoints themselves
  (safeguarded Newton, sliver detection);
* :mod:`~pursuit.cell2d.search`: the complete ownership search, seeded
  with the pursuers' closest points and certified (unimodal ``kappa_i``),
  so that no piece of any width is missed;
* :mod:`~pursuit.cell2d.quadrature`: Gauss-Legendre nodes on the pieces
  (graded towards a nearby pole of the owner's ray length), adaptive
  halving, and the fused first pass that shares the Newton step's
  evaluation with the nodes (a typical cell costs two boundary evaluations;
  its Newton steps' tests in :mod:`~pursuit.cell2d.fusedsteps`);
* :mod:`~pursuit.cell2d.polepieces`: the pieces that end next to a pole
  of their owner's ray length (graded cuts; Green's ``r'`` term integrated
  exactly, with the closing radial segments at their breakpoints);
* :mod:`~pursuit.cell2d.integrands`: area (Green's theorem) and the
  explicit and implicit area fluxes (paper eqs. 6, 8) over those nodes;
* :mod:`~pursuit.cell2d.walls`: the walls of a convex arena as owners of
  the normal rays (``V_E ∩ A`` with ``E`` inside ``A``), with the search's
  certificate extended to them;
* :mod:`~pursuit.cell2d.walled`: the cell in an arena as pursuer curves and
  exact wall segments, clipped exactly where ``E`` reaches through walls;
* :mod:`~pursuit.cell2d.cell`: :class:`Cell2D`, composing the above.

All plane vectors are complex numbers internally, to keep the number of
numpy calls per evaluation small; steps over a handful of pieces, brackets
or poles run on Python floats, with the same operations in the same order
as their vectorised forms (``tests/test_cell2d_fastpaths.py``).
"""

from .cell import Cell2D

__all__ = ["Cell2D"]
