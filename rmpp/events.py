"""When timed environment events fire, and the CHANGE buffer (``method.md`` section 5).

An :class:`~rmpp.environment.EnvironmentEvent` fires once its trigger is reached:

* ``time_s``: when the mission clock (seconds since the mission began) reaches it;
* ``stage`` + ``cells``: when, in the 1-based stage ``stage``, the team has made
  ``cells`` cell moves (``cells = 0`` fires as the stage begins).

A fired INSTANT CHANGE is applied at once and asks for a replan; a fired CHANGE
goes to the buffer, which the next replan empties in firing order.  Events that
fire together are taken in scenario order.  An event whose trigger is never reached
(a stage that ended with fewer moves, a time after the mission's end) does not fire;
:meth:`EventQueue.unfired` names each with the reason, so nothing disappears
silently.

This module only keeps the books; :mod:`rmpp.runtime` applies the updates.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from rmpp.environment import EnvironmentEvent

__all__ = ["EventQueue", "FiredEvent"]


@dataclass(frozen=True)
class FiredEvent:
    """An event at the moment it fired."""

    position: int  # position in the scenario's event list
    event: EnvironmentEvent
    time_s: float  # mission clock when it fired, s
    stage: int  # 1-based stage it fired in
    stage_moves: int  # team cell moves in that stage so far


class EventQueue:
    """The scenario's events not yet fired, and the buffer of fired CHANGE events.

    Parameters
    ----------
    events:
        The scenario's events, in scenario order (their position in this sequence
        identifies them).
    """

    def __init__(self, events: Sequence[EnvironmentEvent]):
        self._pending: list[tuple[int, EnvironmentEvent]] = list(enumerate(events))
        self._buffer: list[FiredEvent] = []
        self.fired: list[FiredEvent] = []

    @staticmethod
    def _due(ev: EnvironmentEvent, time_s: float, stage: int, stage_moves: int) -> bool:
        if ev.time_s is not None:
            return time_s >= ev.time_s
        return ev.stage == stage and stage_moves >= (ev.cells or 0)

    def fire(self, time_s: float, stage: int, stage_moves: int) -> list[FiredEvent]:
        """Fire every pending event due now, in scenario order.

        Parameters
        ----------
        time_s:
            Mission clock, s.
        stage:
            Current 1-based stage.
        stage_moves:
            Team cell moves made in this stage so far.

        Returns
        -------
        list of FiredEvent
            The events that fired now; CHANGE events among them are also buffered.
        """
        out: list[FiredEvent] = []
        keep: list[tuple[int, EnvironmentEvent]] = []
        for pos, ev in self._pending:
            if self._due(ev, time_s, stage, stage_moves):
                f = FiredEvent(pos, ev, time_s, stage, stage_moves)
                out.append(f)
                if ev.kind == "change":
                    self._buffer.append(f)
            else:
                keep.append((pos, ev))
        self._pending = keep
        self.fired.extend(out)
        return out

    def next_time(self) -> float | None:
        """Earliest ``time_s`` among pending time-triggered events (None if none)."""
        times = [ev.time_s for _, ev in self._pending if ev.time_s is not None]
        return min(times) if times else None

    def take_buffer(self) -> list[FiredEvent]:
        """Empty the CHANGE buffer (firing order) for a replan to apply."""
        out, self._buffer = self._buffer, []
        return out

    @property
    def buffered(self) -> tuple[FiredEvent, ...]:
        return tuple(self._buffer)

    @property
    def pending(self) -> tuple[tuple[int, EnvironmentEvent], ...]:
        return tuple(self._pending)

    def unfired(self, stage: int, stage_moves: int, time_s: float) -> list[tuple[int, str]]:
        """Why each pending event did not fire, for a mission that ended now.

        Parameters
        ----------
        stage, stage_moves, time_s:
            Where the mission ended (1-based stage, moves in it, mission clock in s).
        """
        out = []
        for pos, ev in self._pending:
            if ev.time_s is not None:
                why = f"mission ended at t={time_s:.3f} s, before t={ev.time_s} s"
            elif ev.stage is not None and ev.stage < stage:
                why = f"stage {ev.stage} ended before {ev.cells} cell moves"
            elif ev.stage == stage:
                why = f"stage {stage} ended after {stage_moves} < {ev.cells} cell moves"
            else:
                why = f"mission ended in stage {stage}, before stage {ev.stage}"
            out.append((pos, why))
        return out
