"""The extremes suite: every model through the corners of its inputs (benchmarks/extremes.py).

Each corner must end as it says (converged to an answer its check supports, a
limit point reported as such, or a refusal naming the input); pytest-timeout stops a
hang. Its wall time against its bound is the benchmark's figure (docs/validation.md's
table), not asserted here: a cold kernel cache or a busy machine would make it a timed
test. Where the model takes viscous steps far beyond η̄, the seed paper's
explicit Euler update, driven by the same steps, must diverge where ours holds. The table in docs/validation.md is this suite's output.
"""

from __future__ import annotations

import math

import pytest

from sources import load_script

extremes = load_script("benchmarks/extremes.py")
CORNERS = {corner.id: corner for corner in extremes.corners() if corner.in_suite}


@pytest.mark.slow  # every model, each structure compiled first: minutes from a cold kernel cache
@pytest.mark.timeout(300)
@pytest.mark.parametrize("corner_id", list(CORNERS))
def test_the_corner_ends_as_it_says(corner_id):
    corner = CORNERS[corner_id]
    outcome = corner.run()
    assert outcome.status == corner.expect, outcome
    assert outcome.answered, outcome.check  # the bound is the benchmark's (above): not asserted here
    if outcome.baseline:
        assert outcome.baseline.startswith("explicit Euler fails"), outcome.baseline


def test_the_explicit_baseline_is_the_papers_update_and_holds_for_small_steps():
    """The baseline is not set up to fail: it settles with steps below 1, and fails past h = 2, where its
    small-strain amplification factor |1 − h| exceeds 1."""
    assert extremes.explicit_baseline([0.5] * 200).startswith("explicit Euler holds")
    assert extremes.explicit_baseline([3.0] * 50).startswith("explicit Euler fails")
    assert not math.isnan(extremes._free_pullin_V_per_m())
