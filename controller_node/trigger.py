"""When the controller computes a command: on each state (``sample``) or on its own beat (``timer``). Pure Python.

``trigger: sample`` (the default, both modes): the command of sample k is computed as soon
as sample k's estimate is accepted, as the rig's loop computes the torque of a sample
from that sample's reading.

``trigger: timer`` (realtime only): the controller's own 400 Hz wall timer computes and
publishes the saturated command from the freshest accepted state — never from a state
already used: a tick with no state newer than the last one used publishes nothing (the
plant holds the last command). Its beat starts ``trigger_phase_s`` after the first
accepted state arrives, so it keeps that distance behind the plant's beat (both are
steady-clock timers of the same period). :class:`FreshState` keeps that rule and counts.

In lockstep the plant steps when the command of its last sample arrives, so only
``sample`` has a meaning there: ``timer`` is refused (:func:`mode_reason`).
"""

from __future__ import annotations

TRIGGERS = ("sample", "timer")


def mode_reason(trigger: str, lockstep: bool) -> str | None:
    """Why ``trigger`` cannot run in this mode, or None."""
    if trigger == "timer" and lockstep:
        return (
            "timer needs mode realtime (in lockstep the plant steps when the command of its sample "
            "arrives: a command per estimate, trigger sample)"
        )
    return None


class FreshState:
    """The freshest accepted state and whether a timer tick has used it yet.

    Counters (reported on /diagnostics): ``ticks`` of the timer, ``commands`` computed
    (one per state used), ``ticks_without_new_state`` (nothing new: no command),
    ``states_unused`` (replaced by a newer state before any tick came).
    """

    def __init__(self):
        self.q = self.qd = None
        self.new = False
        self.ticks = self.commands = self.ticks_without_new_state = self.states_unused = 0

    def put(self, q, qd) -> None:
        """An accepted state (q [rad], q̇ [rad/s], shape (n,))."""
        if self.new:
            self.states_unused += 1
        self.q, self.qd, self.new = q, qd, True

    def take(self):
        """At a tick: the (q, q̇) not used before, or None (then nothing is to be published)."""
        self.ticks += 1
        if not self.new:
            self.ticks_without_new_state += 1
            return None
        self.new = False
        self.commands += 1
        return self.q, self.qd

    def values(self) -> dict:
        return {
            "trigger_ticks": self.ticks,
            "trigger_commands": self.commands,
            "trigger_ticks_without_new_state": self.ticks_without_new_state,
            "trigger_states_unused": self.states_unused,
        }
