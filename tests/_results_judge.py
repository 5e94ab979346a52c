"""An independent judge of one ``results.<policy>.<evader>`` cell of a summary.

The counts are recomputed from the episodes, the Wilson interval by scipy's
``binomtest`` and the percentile bootstrap of the median by hand (4000
resamples from ``default_rng(0)``, as the summary documents), never by the
code under test.
"""

from __future__ import annotations

import numpy as np
import pytest


def check_capture_cell(v, episodes):
    """Assert the capture statistics of cell ``v`` against ``episodes``; True if any was captured."""
    from scipy.stats import binomtest

    times = [e.capture_time for e in episodes if e.captured]
    n = len(episodes)
    assert v["episodes"] == n and v["timeouts"] == n - len(times)
    ci = binomtest(len(times), n).proportion_ci(method="wilson")
    assert v["capture_rate_ci"] == pytest.approx([ci.low, ci.high], abs=1e-9)
    if not times:
        assert v["median_capture_time"] is None and v["median_capture_time_ci"] is None
        return False
    assert v["median_capture_time"] == pytest.approx(np.median(times))
    idx = np.random.default_rng(0).integers(0, len(times), size=(4000, len(times)))
    meds = np.median(np.asarray(times)[idx], axis=1)
    assert v["median_capture_time_ci"] == pytest.approx(list(np.quantile(meds, [0.025, 0.975])))
    return True
