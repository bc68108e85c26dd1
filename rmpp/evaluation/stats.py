"""Binomial confidence intervals for success rates."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Interval", "binomial_interval"]


@dataclass(frozen=True)
class Interval:
    """A success rate ``k / n`` and its confidence interval ``[low, high]``."""

    k: int
    n: int
    low: float
    high: float
    level: float
    method: str

    @property
    def rate(self) -> float:
        return self.k / self.n if self.n else float("nan")

    def contains(self, p: float) -> bool:
        return self.low <= p <= self.high

    def __str__(self) -> str:
        pct = round(100 * self.level)
        return f"{self.rate:.3f} ({self.k}/{self.n}; {pct}% CI {self.low:.3f}-{self.high:.3f})"


def binomial_interval(k: int, n: int, level: float = 0.95, method: str = "wilson") -> Interval:
    """Confidence interval of a binomial proportion (``scipy.stats.binomtest``).

    Parameters
    ----------
    k, n:
        Successes and trials (``0 <= k <= n``).
    level:
        Confidence level in (0, 1).
    method:
        ``"wilson"`` (score interval) or ``"exact"`` (Clopper-Pearson).
    """
    if not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    if method not in ("wilson", "exact"):
        raise ValueError(f"method is 'wilson' or 'exact', got {method!r}")
    if n == 0:
        return Interval(0, 0, 0.0, 1.0, level, method)
    from scipy.stats import binomtest

    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=level, method=method)
    return Interval(int(k), int(n), float(ci.low), float(ci.high), level, method)
