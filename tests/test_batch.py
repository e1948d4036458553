"""planner.sim.batch: many section maps in one call, whichever engine runs them."""
import numpy as np
import pytest

from test_poincare import orbit


@pytest.mark.parametrize("name", ["dsac", "parkourbot"])
def test_batch_maps_the_shooting_fixed_point_onto_itself(name):
    from climb.planner.sim.batch import batch_map
    m, p, sec, _c, o = orbit(name)
    s = o.points[0]
    # the fixed point (from Newton on the shooting system), a NaN point, and the fixed point under
    # another parameter vector in the same call
    p2 = p.copy()
    p2[0] *= 1.05
    res = batch_map(m, sec, np.vstack([s, np.full_like(s, np.nan), s]), np.vstack([p, p, p2]))
    assert res.outcomes[1] == "invalid_input" and np.all(np.isnan(res.images[1]))
    assert res.outcomes[0] == "completed"
    assert np.max(np.abs(sec.diff(res.images[0], s))) < 1e-8
    # another mass moves the image off the point: the per-row parameters were used
    assert res.outcomes[2] != "completed" or np.max(np.abs(sec.diff(res.images[2], s))) > 1e-6


def test_batch_rejects_wrong_point_width_and_engine():
    from climb.planner.sim.batch import batch_map
    from climb.planner.sim.model import ModelError
    m, p, sec, _c, o = orbit("dsac")
    with pytest.raises(ModelError, match="3 values"):
        batch_map(m, sec, np.zeros((2, 2)), p)
    with pytest.raises(ModelError, match="unknown engine"):
        batch_map(m, sec, o.points[0], p, engine="gpu")
