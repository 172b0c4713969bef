"""The sampling error of a time average: how many independent samples a correlated series holds.

A time average of a fluctuating series (the bulk stress of a suspension whose particles keep
rearranging) has a statistical error besides the discretisation error of its rows
(bpf.particles.correction): the rows are correlated, so n rows hold only n/(2τ) independent
samples, τ being the integrated autocorrelation time counted in rows (Madras & Sokal, J. Stat.
Phys. 50, 1988; Sokal, Monte Carlo methods in statistical mechanics, 1997):

    τ = 1/2 + Σ_{k=1}^{M} ρ_k,        Var(x̄) ≈ 2τ σ²/n,                    (S)

with ρ_k the normalised autocovariance at lag k and σ² the series' variance. The sum stops at
the window M, the smallest with M ≥ c τ(M) (c = 5): summing every lag would give an estimate
whose variance does not fall with n. The error bar is itself an estimate, of relative
precision about ½ √(2(2M + 1)/n) (Madras & Sokal); when no window up to n/4 satisfies
M ≥ c τ(M), the window is too short for τ to be measured, the sum is cut at n/4 and the
result is flagged unreliable (for a positively correlated series it then underestimates).

(S) assumes a stationary series, so the averaging window (``output.average_window``) should
start after the start-up. A deterministic periodic series (one particle in its orbit) has no
sampling error: the error of its time average is the remainder of the last partial period,
and this estimate does not measure it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

#: the window constant c of M ≥ c τ(M) (Sokal: 4–10 for a series with a single exponential decay)
WINDOW_CONSTANT = 5.0


@dataclass(frozen=True)
class SamplingError:
    """The standard error of a time average and what it rests on."""

    error: float  # standard error of the mean, √(2τσ²/n) of (S)
    correlation_time: float  # τΔt in time units: the variance of the mean over T is 2 τΔt σ²/T
    independent_samples: float  # n/(2τ)
    precision: float  # relative uncertainty of ``error`` itself, ½ √(2(2M + 1)/n)
    reliable: bool  # the automatic window was found (M ≤ n/4); else a lower bound for ρ > 0

    def as_dict(self) -> dict[str, float | bool]:
        return asdict(self)


def autocorrelation(x: np.ndarray) -> np.ndarray:
    """ρ_k, k = 0 … n−1: the normalised autocovariance (1/n Σ, the mean removed), by FFT."""
    y = np.asarray(x, dtype=float) - np.mean(x)
    n = len(y)
    f = np.fft.rfft(y, 2 * n)  # zero padding: the linear, not the circular, correlation
    acov = np.fft.irfft(f * np.conj(f), 2 * n)[:n] / n
    return acov / acov[0]


def uniform_rows(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, float]:
    """The series on equally spaced instants over [t0, t1] (the same number of rows, linear
    interpolation) when its steps differ (an adaptive run), and that spacing."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    dt = (t[-1] - t[0]) / (len(t) - 1)
    steps = np.diff(t)
    if np.all(np.abs(steps - dt) <= 1e-9 * max(abs(dt), abs(t[-1]))):
        return x, dt
    return np.interp(np.linspace(t[0], t[-1], len(t)), t, x), dt


def sampling_error(t: np.ndarray, x: np.ndarray, t0: float | None = None, t1: float | None = None,
                   window_constant: float = WINDOW_CONSTANT) -> SamplingError:
    """The sampling error (S) of the mean of the rows ``x`` at instants ``t`` (increasing), of
    the rows with t0 ≤ t ≤ t1 (to 1e-9) when a window is given (as window_mean's)."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    if t.shape != x.shape or t.ndim != 1:
        raise ValueError(f"sampling_error needs two series of one length, got shapes {t.shape} and {x.shape}")
    if t0 is not None or t1 is not None:
        inside = (t >= (t[0] if t0 is None else t0) - 1e-9) & (t <= (t[-1] if t1 is None else t1) + 1e-9)
        t, x = t[inside], x[inside]
    n = len(x)
    if n < 8:
        return SamplingError(float("nan"), float("nan"), float("nan"), float("nan"), False)
    if not np.all(np.diff(t) > 0):
        raise ValueError("sampling_error needs increasing instants t")
    x, dt = uniform_rows(t, x)
    variance = float(np.var(x))
    if variance <= (1e-14 * max(np.max(np.abs(x)), 1e-300)) ** 2:  # constant to round-off
        return SamplingError(0.0, float(0.5 * dt), float(n), 0.0, True)
    tau = 0.5 + np.cumsum(autocorrelation(x)[1:])  # tau[M − 1] = τ(M)
    lags = np.arange(1, n)
    limit = n // 4
    found = np.flatnonzero(lags[:limit] >= window_constant * tau[:limit])
    m = int(lags[found[0]]) if len(found) else limit
    tau_m = max(float(tau[m - 1]), 0.5)  # never more independent samples than rows
    return SamplingError(error=float(np.sqrt(2.0 * tau_m * variance / n)), correlation_time=float(tau_m * dt),
                         independent_samples=n / (2.0 * tau_m), precision=float(0.5 * np.sqrt(2.0 * (2 * m + 1) / n)),
                         reliable=bool(len(found)))
