"""cvxpy and Clarabel are imported only when an SDP or SOCP is posed (issue 11: start-up cost).

Each check runs a fresh interpreter (``sys.modules`` of this one already holds
cvxpy) and asks it which modules it imported.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOLVERS = ("cvxpy", "clarabel")


def _run(code: str) -> str:
    """Run ``code`` in a fresh interpreter on this source tree; its stdout."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, env=env, timeout=300
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


_LOADED = "import sys; print(sorted(m for m in {'cvxpy', 'clarabel'} if m in sys.modules))"


def test_import_setmem_does_not_import_the_solvers():
    assert _run("import setmem, setmem.sdp, setmem.projection\n" + _LOADED).strip() == "[]"


def test_import_pursuit_does_not_import_the_solvers():
    # pursuit.flux_step / pursuit.guarded import cvxpy when they first build their problems
    assert _run("import setmem, pursuit\n" + _LOADED).strip() == "[]"


def test_closed_form_steps_and_membership_do_not_import_the_solvers():
    code = """
    import numpy as np
    from setmem import Ellipsoid, SetMembershipFilter, intersection, minkowski_sum

    E = Ellipsoid([0.0, 1.0], [[2.0, 0.3], [0.3, 1.0]])
    W = Ellipsoid.ball([0.0, 0.0], 0.1)
    V = Ellipsoid.ball([0.0, 0.0], 1.0)
    for method in ("volume", "trace"):
        f = SetMembershipFilter(E, disturbance=W, noise=V, method=method)
        f.predict()
        f.update(np.array([0.1, 0.9]))
        f.predict_update(np.array([0.2, 0.8]))
        minkowski_sum(E, W, method=method)
        intersection(E, Ellipsoid.ball([0.5, 0.5], 1.0), method=method)
    E.contains(np.zeros(2)), E.gauge(np.zeros((3, 2))), E.closest_point([5.0, 5.0]), E.distance([4.0, 0.0])
    """
    assert _run(code + _LOADED).strip() == "[]"


@pytest.mark.slow  # a whole reproduce run in a fresh interpreter
def test_a_reproduce_episode_does_not_import_the_solvers(tmp_path):
    """One scenario of ``python -m pursuit reproduce`` (closed-form filter) poses no SDP or SOCP."""
    out = str(tmp_path / "r")
    code = f"""
    import sys
    import pursuit
    from pursuit.cli import main

    print(sorted(m for m in {SOLVERS!r} if m in sys.modules))
    main(["reproduce", "--scenarios", "1", "--workers", "1", "--no-figures", "--quiet", "--out", {out!r}])
    """
    lines = _run(code + _LOADED).strip().splitlines()
    before, after = (line for line in lines if line.startswith("["))
    assert before == "[]" and after == before  # neither start-up nor the closed-form episode


def test_the_solver_paths_still_work_after_the_lazy_import():
    """SDP (both backends), the fused step and the SOCP projection, in a fresh interpreter."""
    code = """
    import numpy as np
    from setmem import Ellipsoid, Measurement, SDPProblems, minkowski_sum, predict_update
    from setmem.sdp import CLARABEL_STATUS, FastOuterImageSDP, OuterImageSDP, clarabel_status

    E = Ellipsoid([0.0, 0.0], np.eye(2))
    F = Ellipsoid([1.0, 0.0], [[1.0, 0.0], [0.0, 4.0]])
    # the SDP of two balls' sum is the ball of radius 2, solved by each backend
    for backend in ("clarabel", "cvxpy"):
        S = minkowski_sum(E, E, method="sdp", problems=SDPProblems(backend))
        assert np.allclose(S.shape, 4.0 * np.eye(2), atol=1e-6), (backend, S.shape)
        assert S.contains([1.999, 0.0]) and not S.contains([2.01, 0.0])
    meas = Measurement(np.array([0.5, 0.0]), Ellipsoid.ball([0.0, 0.0], 1.0), np.eye(2))
    fused = predict_update(E, F, [meas], method="fused")
    assert fused.contains([0.5, 0.0])
    p = E.closest_point([3.0, 4.0], method="socp")
    assert np.allclose(p, [0.6, 0.8], atol=1e-6), p
    assert isinstance(SDPProblems().get(2, 2, 2), FastOuterImageSDP)
    assert isinstance(SDPProblems("cvxpy").get(2, 2, 2), OuterImageSDP)
    assert CLARABEL_STATUS["Solved"] == "optimal" and callable(clarabel_status)
    print("ok")
    """
    assert _run(code).strip().endswith("ok")


def test_unknown_attribute_of_setmem_sdp_is_an_attribute_error():
    import setmem.sdp

    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        _ = setmem.sdp.nonsense
