"""The trace table (tools.trace) and the batched zmp_outside signal (tools.loop.fill_zmp_outside)."""

import numpy as np

from controller.support import SoleShape, SupportRegion
from tools.loop import fill_zmp_outside
from tools.trace import SIGNALS, Trace


def test_signals_are_views_of_one_table():
    tr = Trace(5, 1e-3, {"extra": 2})
    tr.table[0, tr.row_slice("com", "com_vel")] = [1, 2, 3, 4, 5, 6]
    tr.put("extra", [7.0, 8.0])
    tr.advance()
    assert tr["com"].tolist() == [[1, 2, 3]] and tr["com_vel"].tolist() == [[4, 5, 6]]
    assert tr["extra"].tolist() == [[7.0, 8.0]]
    assert tr.table.shape == (5, sum(SIGNALS.values()) + 2)
    assert np.isnan(tr.data["zeta"][1:]).all()


def test_batched_zmp_outside_equals_the_per_tick_distance():
    """Points inside, outside and on the edges of two alternating regions: the batch gives exactly
    max(signed_distance, 0), tick by tick."""
    sole = SoleShape(0.2, 0.1, 0.08)
    single = SupportRegion.of_soles(sole, [np.array([0.0, 0.1])])
    double = SupportRegion.of_soles(sole, [np.array([0.0, 0.1]), np.array([0.2, -0.1])])
    rng = np.random.default_rng(2)
    n = 600
    tr = Trace(n, 1e-3)
    regions = []
    for k in range(n):
        region = single if (k // 37) % 2 == 0 else double
        if k % 5 == 0:  # on an edge: a vertex pair's interpolation
            v = region.vertices
            i = int(rng.integers(len(v)))
            p = v[i] + rng.uniform() * (v[(i + 1) % len(v)] - v[i])
        else:
            p = rng.uniform([-0.2, -0.25], [0.4, 0.25])
        tr.put("zmp_desired", [p[0], p[1], 0.0])
        tr.regions.append(region)
        regions.append(region)
        tr.advance()
        if k == 250:
            fill_zmp_outside(tr)  # a chunk boundary in the middle of a run of one region
    fill_zmp_outside(tr)
    expected = [max(r.signed_distance(z), 0.0) for r, z in zip(regions, tr["zmp_desired"])]
    assert tr["zmp_outside"][:, 0].tolist() == expected
    assert sum(e > 0 for e in expected) > 100 and not tr.regions
