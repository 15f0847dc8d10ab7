"""The answer type of every test in fldisc."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Verdict:
    """The outcome of a test: ``holds`` is the answer and ``bool(verdict)`` returns it.

    ``reason`` says in words what was decided and how (symbolically, or generically at sampled
    points); ``witness`` is what makes a failing test fail (a bracket, a pair, a point) or
    ``None``; ``steps`` records what was computed on the way, for a chapter to print.
    """

    holds: bool
    reason: str
    witness: Any = None
    steps: tuple = field(default_factory=tuple)

    def __bool__(self) -> bool:
        return bool(self.holds)

    def __repr__(self) -> str:
        head = "holds" if self.holds else "fails"
        return f"Verdict({head}: {self.reason})"
