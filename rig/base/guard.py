"""Input guards and watchdogs of the rig's nodes: a pure core (numpy only, no rclpy).

Every node checks what it receives before it uses it; a message that fails is dropped
(never integrated, never acted on) and counted by reason. The nodes report the counts
on the diagnostics topic (``rig.base.contract.DIAGNOSTICS``) and in a throttled log.

* :func:`check_vector` — a float vector: length, finite, ``|x| <= bound`` per element.
* :func:`check_counts` — an encoder reading: length, int32, and (given the previous
  accepted reading) a jump no larger than ``max_jump_counts`` (wrap-safe).
* :class:`Rejections` — counts per reason, the last reason, and when to log.
* :class:`Watchdog` — samples since the last accepted input; ``tripped`` after
  ``timeout_samples`` without one, clear again at the next accepted input.

Reasons are short fixed strings (``length``, ``nonfinite``, ``magnitude``, ``jump``,
``range``, ``source``: a publisher the plant's strict mode refuses) so that the diagnostics keys are stable.
"""

from __future__ import annotations

import math
import operator

import numpy as np

from rig.base.counter import INT32_MAX, INT32_MIN, wrap_int32_array

LENGTH, NONFINITE, MAGNITUDE, JUMP, RANGE, SOURCE = "length", "nonfinite", "magnitude", "jump", "range", "source"
REASONS = (LENGTH, NONFINITE, MAGNITUDE, JUMP, RANGE, SOURCE)


def check_vector(data, n: int, bound) -> tuple[np.ndarray | None, str | None]:
    """Check a float vector of ``n`` elements.

    Parameters
    ----------
    data : sequence of float
        The message's array.
    n : int
        Required length.
    bound : float or array (n,)
        Largest allowed ``|x_i|`` (same units as ``data``).

    Returns
    -------
    (array (n,), None) if accepted, else (None, reason).

    The checks run on the Python floats of the message (three elements at 400 Hz: a
    numpy reduction per check cost more than the checks themselves); the accepted
    vector is converted once.
    """
    if len(data) != n:
        return None, LENGTH
    if not all(map(math.isfinite, data)):
        return None, NONFINITE
    if any(map(operator.gt, map(abs, data), _per_element(bound, n))):
        return None, MAGNITUDE
    return np.asarray(data, dtype=float), None


def check_counts(data, n: int, previous=None, max_jump_counts=None) -> tuple[np.ndarray | None, str | None]:
    """Check an encoder reading of ``n`` counters (int32, wrapping).

    ``previous``: the last accepted reading (int array) or None; ``max_jump_counts``
    (int or array (n,)): the largest plausible change in one sample, taken modulo 2**32
    (so a counter wrapping from +2**31-1 to -2**31 is a jump of 1). A reading that fails
    is dropped; the next good one is compared with the last accepted one. Checked on
    Python ints, as :func:`check_vector`.
    """
    if len(data) != n:
        return None, LENGTH
    counts = [int(c) for c in data]
    if any(c < INT32_MIN or c > INT32_MAX for c in counts):
        return None, RANGE
    if previous is not None and max_jump_counts is not None:
        before = previous.tolist() if isinstance(previous, np.ndarray) else [int(c) for c in previous]
        bounds = _per_element(max_jump_counts, n)
        if any(abs(wrap_int32_array(c - b)) > lim for c, b, lim in zip(counts, before, bounds)):
            return None, JUMP
    return np.array(counts, dtype=np.int64), None


def _per_element(bound, n: int) -> list:
    """A scalar or (n,) bound as a list of n Python numbers."""
    if isinstance(bound, np.ndarray) and bound.ndim:
        return bound.tolist()
    return [bound] * n


class Rejections:
    """Rejected inputs counted by reason; ``should_log`` at most once per ``log_period_s``."""

    def __init__(self, log_period_s: float = 1.0):
        self.by_reason = {r: 0 for r in REASONS}
        self.accepted = 0
        self.last_reason = ""
        self.log_period_s = float(log_period_s)
        self._last_log_s = None
        self._unlogged = 0

    @property
    def total(self) -> int:
        return sum(self.by_reason.values())

    def accept(self) -> None:
        self.accepted += 1

    def reject(self, reason: str, now_s: float) -> bool:
        """Count one rejection; returns True when the caller should log now (throttled)."""
        self.by_reason[reason] = self.by_reason.get(reason, 0) + 1
        self.last_reason = reason
        self._unlogged += 1
        if self._last_log_s is None or now_s - self._last_log_s >= self.log_period_s:
            self._last_log_s = now_s
            return True
        return False

    def take_unlogged(self) -> int:
        """Rejections since the last log line (including the one being logged); resets."""
        n, self._unlogged = self._unlogged, 0
        return n

    def values(self) -> dict:
        out = {"accepted": self.accepted, "rejected": self.total, "last_rejection": self.last_reason}
        out.update({f"rejected_{r}": v for r, v in self.by_reason.items()})
        return out


class Watchdog:
    """Samples since the last accepted input, against a timeout in samples.

    ``tick()`` once per sample of the guarded loop; ``feed()`` on every accepted input.
    ``tripped`` is true after more than ``timeout_samples`` ticks without a feed (and
    before the first feed, ``armed`` is false: a loop that never had an input is not
    reported as a trip). ``trips`` counts the transitions into the tripped state.
    ``timeout_samples`` = 0 disables the watchdog.
    """

    def __init__(self, timeout_samples: int):
        self.timeout_samples = int(timeout_samples)
        self.since = 0
        self.armed = False
        self.tripped = False
        self.trips = 0

    def feed(self) -> bool:
        """An input arrived; returns True if this clears a trip."""
        self.since = 0
        self.armed = True
        was, self.tripped = self.tripped, False
        return was

    def tick(self) -> bool:
        """One sample passed; returns True if the watchdog trips on this sample."""
        self.since += 1
        if self.timeout_samples > 0 and self.armed and not self.tripped and self.since > self.timeout_samples:
            self.tripped = True
            self.trips += 1
            return True
        return False

    def values(self) -> dict:
        return {
            "watchdog_timeout_samples": self.timeout_samples,
            "samples_since_input": self.since,
            "watchdog_tripped": self.tripped,
            "watchdog_trips": self.trips,
        }
