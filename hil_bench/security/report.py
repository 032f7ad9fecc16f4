"""What the plant's SecOC check rejected, when and why: ``summary.json.security``.

Kept apart from the check itself so that the monitor's summary can fill the section (with
``commands_authenticated: false`` where nothing was authenticated) without importing the
cryptography.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any


class Rejection(Enum):
    """Why the receiver dropped a secured frame (the keys of ``summary.json.security``)."""

    MAC = "mac"  #: the MAC does not verify (forged, bit-flipped, wrong key, other stop)
    FRESHNESS = "freshness"  #: a repeated or old freshness value (replay), or beyond window
    UNAUTHORISED = "unauthorised"  #: an authentic frame that never got a cryptographic PDU


@dataclass
class RejectedAttempt:
    """One rejected frame: when (the receiver's time), which frame, why."""

    t_s: float
    frame: str
    reason: Rejection


@dataclass
class SecurityCounts:
    """What a receiver rejected; ``as_summary`` gives ``summary.json.security``."""

    rejected: dict[Rejection, int] = field(default_factory=lambda: dict.fromkeys(Rejection, 0))
    accepted: int = 0
    corrupt: int = 0  #: cryptographic PDUs whose E2E CRC failed (the link's business)
    late: int = 0  #: authentic frames of the stop before, arrived after the receiver moved on
    orphan_pdus: int = 0  #: PDUs whose authentic frame never came (dropped, like a lost frame)
    #: rejections per frame name and reason (the totals are ``rejected``)
    by_frame: dict[str, dict[str, int]] = field(default_factory=dict)
    attempts: list[RejectedAttempt] = field(default_factory=list)
    max_attempts: int = 1000  #: the first ones are kept with their time

    def reject(self, t_s: float, frame: str, reason: Rejection) -> None:
        self.rejected[reason] += 1
        per = self.by_frame.setdefault(frame, dict.fromkeys((r.value for r in Rejection), 0))
        per[reason.value] += 1
        if len(self.attempts) < self.max_attempts:
            self.attempts.append(RejectedAttempt(t_s, frame, reason))

    @property
    def first_rejected_s(self) -> float | None:
        return self.attempts[0].t_s if self.attempts else None

    def as_summary(self, authenticated: bool = True) -> dict[str, Any]:
        return {
            "commands_authenticated": authenticated,
            "rejected": {r.value: n for r, n in self.rejected.items()},
            "first_rejected_s": self.first_rejected_s,
        }

    def report(self, node: str, max_attempts: int = 100) -> dict[str, Any]:
        """``summary.json.security`` of an authenticating node: the contract's fields, then
        what else it counted and its first ``max_attempts`` rejections with their time."""
        return self.as_summary(True) | {
            "node": node,
            "accepted": self.accepted,
            "late": self.late,
            "corrupt_pdus": self.corrupt,
            "orphan_pdus": self.orphan_pdus,
            "by_frame": {name: dict(c) for name, c in self.by_frame.items()},
            "attempts": [
                {"t_s": a.t_s, "frame": a.frame, "reason": a.reason.value}
                for a in self.attempts[:max_attempts]
            ],
        }


def unauthenticated_summary() -> dict[str, Any]:
    """``summary.json.security`` of a run whose commands were not authenticated."""
    return SecurityCounts().as_summary(authenticated=False)
