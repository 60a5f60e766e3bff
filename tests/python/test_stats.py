"""The Wilson interval against SciPy's, and exact at the ends."""

import pytest
from scipy.stats import binomtest

from tabgrasp.bench import wilson_interval


@pytest.mark.parametrize("successes, trials", [(0, 6), (1, 6), (3, 7), (183, 200), (199, 200)])
def test_the_wilson_interval_is_scipys(successes, trials):
    reference = binomtest(successes, trials).proportion_ci(method="wilson")
    assert wilson_interval(successes, trials) == pytest.approx(
        (reference.low, reference.high), abs=1e-12
    )


def test_the_interval_holds_the_rate_exactly_at_the_ends():
    """Bug fixed: at 0 successes of 6 the lower bound came out 2.8e-17, above the rate."""
    for trials in (1, 6, 200, 1000):
        assert wilson_interval(0, trials)[0] == 0.0
        assert wilson_interval(trials, trials)[1] == 1.0
    with pytest.raises(ValueError):
        wilson_interval(3, 2)
