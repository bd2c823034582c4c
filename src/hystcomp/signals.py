"""Reference signals and external interference (disturbances).

Every reference generator takes ``sample_time`` :math:`T_s` and ``duration`` and returns a
:class:`Signal` ``(t, values)`` with ``t_k = k T_s`` for ``k = 0 .. round(duration/Ts) - 1``.
Disturbances are :class:`Disturbance` objects that also say where they enter the loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ._limits import check_memory
from ._validation import as_float, as_signal, as_vector, check_same_length
from .errors import ValidationError

__all__ = ["Signal", "Disturbance", "time_axis", "sinusoid", "one_sided_sinusoid",
           "decaying_sinusoid", "triangle", "multisine", "staircase", "random_interference",
           "band_limited_noise", "step_disturbance"]


@dataclass(frozen=True, eq=False)
class Signal:
    """A sampled signal: times ``t`` (s) and ``values``; unpacks as ``t, r = signal``."""

    t: np.ndarray
    values: np.ndarray

    def __iter__(self):
        return iter((self.t, self.values))

    def __len__(self) -> int:
        return int(self.values.size)

    @property
    def sample_time(self) -> float:
        """:math:`T_s` (s)."""
        return float(self.t[1] - self.t[0]) if self.t.size > 1 else float("nan")


@dataclass(frozen=True, eq=False)
class Disturbance:
    """External interference ``values`` and where it enters: ``"output"`` (added to the
    measured displacement, the paper's setting) or ``"input"`` (added to the actuator command)."""

    t: np.ndarray
    values: np.ndarray
    entry: str = "output"

    def __post_init__(self) -> None:
        if self.entry not in ("output", "input"):
            raise ValidationError(f"entry of Disturbance must be 'output' or 'input'; got "
                                  f"{self.entry!r}")
        t = as_signal(self.t, "t", "Disturbance")
        v = as_signal(self.values, "values", "Disturbance")
        check_same_length(t, "t", v, "values", "Disturbance")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "values", v)

    def __len__(self) -> int:
        return int(self.values.size)


def time_axis(sample_time: float, duration: float, owner: str = "time_axis") -> np.ndarray:
    """``t_k = k Ts`` for ``k = 0 .. N-1`` with ``N = round(duration / Ts)`` (at least 1)."""
    ts = as_float(sample_time, "sample_time", owner, low=0.0, low_open=True)
    dur = as_float(duration, "duration", owner, low=0.0, low_open=True)
    # the time axis and the signal built on it, a few float64 arrays of N samples
    check_memory(4 * 8.0 * dur / ts, f"{owner} with {dur / ts:.3g} samples")
    n = int(round(dur / ts))
    if n < 1:
        raise ValidationError(f"duration of {owner} must be at least one sample_time = {ts:g}; "
                              f"got {dur!r}")
    return ts * np.arange(n)


def _common(owner, amplitude, frequency, sample_time, duration, allow_zero_freq=False):
    amp = as_float(amplitude, "amplitude", owner, low=0.0)
    f = as_float(frequency, "frequency", owner, low=0.0, low_open=not allow_zero_freq)
    return amp, f, time_axis(sample_time, duration, owner)


def sinusoid(amplitude: float, frequency: float, sample_time: float, duration: float, *,
             offset: float = 0.0, phase: float = 0.0) -> Signal:
    """:math:`r(t) = c + A \\sin(2\\pi f t + \\varphi)`."""
    amp, f, t = _common("sinusoid", amplitude, frequency, sample_time, duration)
    c = as_float(offset, "offset", "sinusoid")
    ph = as_float(phase, "phase", "sinusoid")
    return Signal(t, c + amp * np.sin(2 * np.pi * f * t + ph))


def one_sided_sinusoid(amplitude: float, frequency: float, sample_time: float, duration: float,
                       *, offset: float | None = None) -> Signal:
    """A sinusoid that starts at rest at its minimum: :math:`r(t) = c - A\\cos(2\\pi f t)`.

    ``offset`` :math:`c` defaults to ``amplitude``, so ``r`` spans ``[0, 2A]`` and ``r(0) = 0``
    (the one-sided excitation of an MSMA actuator, which starts unextended).
    """
    amp, f, t = _common("one_sided_sinusoid", amplitude, frequency, sample_time, duration)
    c = amp if offset is None else as_float(offset, "offset", "one_sided_sinusoid")
    return Signal(t, c - amp * np.cos(2 * np.pi * f * t))


def decaying_sinusoid(amplitude: float, frequency: float, sample_time: float, duration: float,
                      *, offset: float | None = None, decay_time: float | None = None) -> Signal:
    """One-sided decaying sinusoid :math:`r(t) = c - A e^{-t/T_d}\\cos(2\\pi f t)`.

    Each period reverses inside the previous one, so it traces nested minor loops (and excites
    every threshold of an identified PI model). ``offset`` defaults to ``amplitude`` and
    ``decay_time`` :math:`T_d` to ``duration / 3``; the first half period reaches ``c + A``
    only approximately (by :math:`e^{-1/(2 f T_d)}`).
    """
    owner = "decaying_sinusoid"
    amp, f, t = _common(owner, amplitude, frequency, sample_time, duration)
    c = amp if offset is None else as_float(offset, "offset", owner)
    td = (as_float(duration, "duration", owner) / 3.0 if decay_time is None else
          as_float(decay_time, "decay_time", owner, low=0.0, low_open=True))
    return Signal(t, c - amp * np.exp(-t / td) * np.cos(2 * np.pi * f * t))


def triangle(amplitude: float, frequency: float, sample_time: float, duration: float, *,
             offset: float | None = None) -> Signal:
    """Symmetric triangle wave from ``c - A`` (at t = 0) up to ``c + A`` and back, period 1/f.

    :math:`r(t) = c - A + 2A\\,(1 - |2\\{f t\\} - 1|)` with :math:`\\{\\cdot\\}` the
    fractional part; ``offset`` defaults to ``amplitude`` (one-sided, starts at 0).
    """
    amp, f, t = _common("triangle", amplitude, frequency, sample_time, duration)
    c = amp if offset is None else as_float(offset, "offset", "triangle")
    phase = np.mod(f * t, 1.0)
    return Signal(t, c - amp + 2.0 * amp * (1.0 - np.abs(2.0 * phase - 1.0)))


def multisine(amplitudes, frequencies, sample_time: float, duration: float, *,
              offset: float = 0.0, phases=None) -> Signal:
    """:math:`r(t) = c + \\sum_j A_j \\sin(2\\pi f_j t + \\varphi_j)` (phases default to 0)."""
    owner = "multisine"
    amps = as_vector(amplitudes, "amplitudes", owner)
    freqs = as_vector(frequencies, "frequencies", owner)
    check_same_length(amps, "amplitudes", freqs, "frequencies", owner)
    if np.any(amps < 0) or np.any(freqs <= 0):
        raise ValidationError(f"amplitudes of {owner} must be >= 0 and frequencies > 0; got "
                              f"amplitudes {amps.tolist()} and frequencies {freqs.tolist()}")
    ph = np.zeros_like(amps) if phases is None else as_vector(phases, "phases", owner,
                                                              length=amps.size)
    t = time_axis(sample_time, duration, owner)
    c = as_float(offset, "offset", owner)
    return Signal(t, c + np.sin(2 * np.pi * np.outer(t, freqs) + ph) @ amps)


def staircase(levels, step_duration: float, sample_time: float, duration: float) -> Signal:
    """Piecewise-constant reference: ``levels[j]`` held for ``step_duration`` each, cycled."""
    owner = "staircase"
    lv = as_vector(levels, "levels", owner)
    hold = as_float(step_duration, "step_duration", owner, low=0.0, low_open=True)
    t = time_axis(sample_time, duration, owner)
    # The small offset makes t = j*hold land on step j despite round-off in k*Ts.
    idx = np.floor(t / hold + 1e-9).astype(np.int64) % lv.size
    return Signal(t, lv[idx])


def random_interference(max_amplitude: float, sample_time: float, duration: float, *,
                        hold_time: float = 0.01, seed=None, entry: str = "output") -> Disturbance:
    """The paper's external interference: a seeded random signal bounded by ``max_amplitude``.

    Knots :math:`d_j \\sim U(-D, D)` every ``hold_time``, linearly interpolated; the signal
    reaches :math:`\\max|d| \\le D` (= ``max_amplitude``, 0.02 mm in the paper) exactly at the
    knots. The correlation time ``hold_time`` (default 10 ms = 100 samples at 10 kHz) is an
    assumption: the paper's hybrid PID halves the interference error, which a white per-sample
    signal would not allow; ``hold_time = sample_time`` gives a white sequence.

    References
    ----------
    Zhou et al. 2016, section 3.1 ("a random data set ... maximum amplitude is 0.02 mm", Fig. 11).
    """
    owner = "random_interference"
    amp = as_float(max_amplitude, "max_amplitude", owner, low=0.0)
    t = time_axis(sample_time, duration, owner)
    hold = as_float(hold_time, "hold_time", owner, low=0.0, low_open=True)
    rng = np.random.default_rng(seed)
    n_knots = int(np.ceil(t[-1] / hold)) + 2
    knots = rng.uniform(-amp, amp, n_knots)
    return Disturbance(t, np.interp(t, hold * np.arange(n_knots), knots), entry)


def band_limited_noise(rms: float, cutoff: float, sample_time: float, duration: float, *,
                       seed=None, entry: str = "output") -> Disturbance:
    """Gaussian white noise low-pass filtered (4th-order Butterworth, forward-backward, i.e.
    zero phase) at ``cutoff`` Hz and rescaled to the given ``rms`` exactly."""
    owner = "band_limited_noise"
    level = as_float(rms, "rms", owner, low=0.0)
    t = time_axis(sample_time, duration, owner)
    nyquist = 0.5 / as_float(sample_time, "sample_time", owner)
    fc = as_float(cutoff, "cutoff", owner, low=0.0, high=nyquist, low_open=True, high_open=True)
    from scipy.signal import butter, sosfiltfilt  # imported here: keeps `import hystcomp` light

    # Filter a longer record and keep its middle, so the filter's start-up transients (which
    # are broadband) stay outside the returned window.
    pad = int(np.ceil(5.0 / (fc * float(sample_time))))
    white = np.random.default_rng(seed).standard_normal(t.size + 2 * pad)
    white = sosfiltfilt(butter(4, fc / nyquist, output="sos"), white)[pad:pad + t.size]
    scale = np.sqrt(np.mean(white ** 2))
    return Disturbance(t, white * (level / scale) if scale > 0 else white, entry)


def step_disturbance(amplitude: float, step_time: float, sample_time: float, duration: float,
                     *, entry: str = "output") -> Disturbance:
    """``0`` before ``step_time``, ``amplitude`` from it on."""
    owner = "step_disturbance"
    amp = as_float(amplitude, "amplitude", owner)
    t0 = as_float(step_time, "step_time", owner, low=0.0)
    t = time_axis(sample_time, duration, owner)
    return Disturbance(t, np.where(t >= t0 - 1e-12, amp, 0.0), entry)
