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


def percentiles(values, qs=(50, 90, 99)) -> dict:
    """{pNN: value} with numpy's 'higher' method (an observed value), plus n and max; None where empty."""
    import numpy as np

    a = np.asarray([v for v in values if v is not None], dtype=float)
    out = {"n": int(a.size)}
    for q in qs:
        out[f"p{q}"] = float(np.percentile(a, q, method="higher")) if a.size else None
    out["max"] = float(a.max()) if a.size else None
    return out
