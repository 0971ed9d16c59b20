"""Bus traffic counters: how many transactions, and how many went wrong and were retried."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Counts:
    """Counters of one servo, or of the whole bus."""

    transactions: int = 0
    retries: int = 0
    timeouts: int = 0
    corrupt: int = 0


@dataclass
class BusStats:
    """Totals and per-servo counts (a sync write, addressed to all, counts in the total only)."""

    total: Counts = field(default_factory=Counts)
    per_servo: dict[int, Counts] = field(default_factory=dict)
    # The counters a transaction to a set of servos adds to, found once per set: the
    # control loop counts twice a cycle.
    _groups: dict[tuple[int, ...], tuple[Counts, ...]] = field(
        default_factory=dict, init=False, repr=False, compare=False)

    def servo(self, servo_id: int) -> Counts:
        """The counts of ``servo_id`` (zeros if it was never addressed)."""
        return self.per_servo.setdefault(servo_id, Counts())

    def _group(self, servo_ids: tuple[int, ...]) -> tuple[Counts, ...]:
        group = self._groups.get(servo_ids)
        if group is None:
            group = self._groups[servo_ids] = (self.total,
                                               *(self.servo(i) for i in servo_ids))
        return group

    def count(self, servo_ids: tuple[int, ...], what: str) -> None:
        """Add one to counter ``what`` in the total and for each servo of ``servo_ids``."""
        for counts in self._group(servo_ids):
            setattr(counts, what, getattr(counts, what) + 1)
