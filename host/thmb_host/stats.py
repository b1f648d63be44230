"""Statistical statements of a campaign: exact binomial (Clopper-Pearson) bounds and the sample sizes they need.

    >>> from thmb_host.stats import cp_upper, samples_needed
    >>> round(cp_upper(0, 4272), 6)          # no false alarm in 4,272 runs: p < 7.0e-4 at 95 % (one-sided)
    0.000701
    >>> samples_needed(1e-6)                 # zero events in n trials show p < 1e-6 at 95 % from n = 2,995,731
    2995731

All bounds are one-sided at ``confidence`` (default 0.95): the upper bound U of a rate from k events in n trials is
the p with P(X <= k | n, p) = 1 - confidence (scipy's exact binomial test, ``method="exact"``; for k = 0 it is
1 - (1 - confidence)**(1/n)); the lower bound L solves P(X >= k | n, p) = 1 - confidence. They assume independent
trials with one common probability: right for runs with independent draws, an approximation for the samples of
one run (consecutive samples of a run are correlated; the per-run bound does not need that assumption).
"""
from __future__ import annotations

import math

CONFIDENCE = 0.95


def _ci(k: int, n: int, alternative: str, confidence: float):
    from scipy.stats import binomtest

    return binomtest(int(k), int(n), alternative=alternative).proportion_ci(confidence_level=confidence,
                                                                           method="exact")


def cp_upper(k: int, n: int, confidence: float = CONFIDENCE) -> float | None:
    """Exact one-sided upper confidence bound of a rate from k events in n trials (None for n = 0)."""
    if n <= 0:
        return None
    if k >= n:
        return 1.0
    return float(_ci(k, n, "less", confidence).high)


def cp_lower(k: int, n: int, confidence: float = CONFIDENCE) -> float | None:
    """Exact one-sided lower confidence bound of a rate from k events in n trials (None for n = 0)."""
    if n <= 0:
        return None
    if k <= 0:
        return 0.0
    return float(_ci(k, n, "greater", confidence).low)


def samples_needed(p_target: float, confidence: float = CONFIDENCE) -> int:
    """Trials with zero events needed to show rate < p_target: the least n with (1 - p)^n <= 1 - confidence,
    n = ceil(ln(1 - confidence) / ln(1 - p))."""
    if not 0.0 < p_target < 1.0:
        raise ValueError(f"target rate must be in (0, 1), got {p_target!r}")
    n = math.log(1.0 - confidence) / math.log1p(-p_target)
    m = math.ceil(n - 1e-9)
    return m if (1.0 - p_target) ** m <= 1.0 - confidence else m + 1


def rate_block(k: int, n: int, confidence: float = CONFIDENCE) -> dict:
    """{events, trials, rate, upper}: a count with its rate and exact upper bound."""
    return {"events": int(k), "trials": int(n), "rate": (k / n) if n else None,
            f"upper{round(confidence * 100)}": cp_upper(k, n, confidence)}


class Histogram:
    """Counts of observed values (the latencies of a campaign: small integers in cycles), from which the
    percentiles are exact: the same values as numpy's ``np.percentile(a, q, method="higher")`` over the list of
    observations, in memory bounded by the number of distinct values instead of the number of observations."""

    __slots__ = ("counts", "n")

    def __init__(self):
        self.counts: dict = {}
        self.n = 0

    def add(self, v) -> None:
        if v is not None:
            self.counts[v] = self.counts.get(v, 0) + 1
            self.n += 1

    def max(self):
        """The largest observation as it was added (None where empty)."""
        return max(self.counts) if self.counts else None

    def percentile(self, q) -> float | None:
        """numpy's 'higher' percentile: the observation of rank ceil((n - 1) * q / 100) (0-based, in the float64
        arithmetic numpy uses), as a float; None where empty."""
        import numpy as np

        if not self.n:
            return None
        k = int(np.ceil((self.n - 1) * np.true_divide(q, np.float64(100))))
        k = min(max(k, 0), self.n - 1)
        seen = 0
        for v in sorted(self.counts):
            seen += self.counts[v]
            if seen > k:
                return float(v)
        raise AssertionError("unreachable")  # pragma: no cover

    def summary(self, qs=(50, 90, 99)) -> dict:
        """{n, pNN..., max} as :func:`percentiles` gives it."""
        out = {"n": self.n}
        for q in qs:
            out[f"p{q}"] = self.percentile(q)
        out["max"] = float(self.max()) if self.n else None
        return out


def percentiles(values, qs=(50, 90, 99)) -> dict:
    """{pNN: value} with numpy's 'higher' method (an observed value), plus n and max; None where empty."""
    h = Histogram()
    for v in values:
        h.add(v)
    return h.summary(qs)
