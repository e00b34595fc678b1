"""Verdict rules for the paper's claims, fixed in code before anything is measured.

Each claim the report judges is a :class:`Claim`: the paper's statement, the paper's value as printed (with its
rounding), what we measure, and a :class:`Rule`. The claims are module-level constants of the figure modules, so a
rule cannot be bent to fit a number: the measurement only supplies the value the rule is applied to. The report
prints each rule's :meth:`Rule.describe` beside its verdict.

Verdicts: ``agrees``, ``partly``, ``differs``; ``not independently testable`` for a claim our code can only
restate (the rule says why), and ``not checked`` for a step that was skipped or a measurement that came out NaN.
Every comparison is inclusive ("at least", "at most", "within"); a NaN never passes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Sequence

AGREES, PARTLY, DIFFERS = "agrees", "partly", "differs"
UNTESTABLE, NOT_CHECKED = "not independently testable", "not checked"
#: every verdict a report may state
VERDICTS = (AGREES, PARTLY, DIFFERS, UNTESTABLE, NOT_CHECKED)

_EDGE = 1e-9  # relative slack so that a value exactly on a rounding edge (10.55 for 10.5 +- 0.05) is inside


def _finite(value: float, name: str) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value


class Rule:
    """How one claim is judged: :meth:`judge` maps the measurement to a verdict, :meth:`describe` says how."""

    def judge(self, measured) -> str:
        raise NotImplementedError

    def describe(self, measure: str) -> str:
        raise NotImplementedError


@dataclass(frozen=True)
class Rounded(Rule):
    """The paper's rounded number against ours: agrees when ours lies within the paper's own rounding of it.

    ``step`` is the unit of the paper's last printed digit (10.5 -> 0.1): agrees when |ours - value| <= step / 2.
    ``or_less`` reads "value or less": agrees when ours <= value + step / 2.
    """

    value: float
    step: float
    unit: str
    or_less: bool = False

    def __post_init__(self) -> None:
        _finite(self.value, "Rounded.value")
        if not _finite(self.step, "Rounded.step") > 0.0:
            raise ValueError(f"Rounded.step must be > 0 (the unit of the paper's last digit), got {self.step}")

    def judge(self, measured: float) -> str:
        measured = float(measured)
        if math.isnan(measured):
            return NOT_CHECKED
        half = 0.5 * self.step * (1.0 + _EDGE)
        inside = measured <= self.value + half if self.or_less else abs(measured - self.value) <= half
        return AGREES if inside else DIFFERS

    def describe(self, measure: str) -> str:
        lo, hi = self.value - self.step / 2, self.value + self.step / 2
        if self.or_less:
            return (f"agrees when {measure} is at most {hi:g} {self.unit} (the paper's {self.value:g} {self.unit} "
                    f"or less, within its rounding of ±{self.step / 2:g} {self.unit}); differs otherwise")
        return (f"agrees when {measure} lies within the paper's rounding of {self.value:g} {self.unit} "
                f"({lo:g}-{hi:g} {self.unit}); differs otherwise")


@dataclass(frozen=True)
class Bound(Rule):
    """One number against fixed limits: agrees at or beyond ``agree``, partly at or beyond ``partly``.

    ``above``: "beyond" means >= (else <=). ``reason`` says where the limits come from.
    """

    agree: float
    unit: str
    reason: str
    above: bool = True
    partly: float | None = None

    def __post_init__(self) -> None:
        _finite(self.agree, "Bound.agree")
        if self.partly is not None:
            _finite(self.partly, "Bound.partly")
            if (self.partly > self.agree) if self.above else (self.partly < self.agree):
                raise ValueError(f"Bound.partly ({self.partly}) must be a weaker limit than Bound.agree "
                                 f"({self.agree}) ({'<=' if self.above else '>='} it)")

    def _meets(self, measured: float, limit: float) -> bool:
        return measured >= limit if self.above else measured <= limit

    def judge(self, measured: float) -> str:
        measured = float(measured)
        if math.isnan(measured):
            return NOT_CHECKED
        if self._meets(measured, self.agree):
            return AGREES
        if self.partly is not None and self._meets(measured, self.partly):
            return PARTLY
        return DIFFERS

    def describe(self, measure: str) -> str:
        word = "at least" if self.above else "at most"
        text = f"agrees when {measure} is {word} {self.agree:g}{_unit(self.unit)}"
        if self.partly is not None:
            text += f"; partly when {word} {self.partly:g}{_unit(self.unit)}"
        return f"{text}; differs otherwise ({self.reason})"


@dataclass(frozen=True)
class Tally(Rule):
    """Several cases, each against one limit: agrees when every case passes, partly when ``partly`` of them do
    ("any": at least one, "half": at least half, "never": no partial verdict)."""

    limit: float
    unit: str
    reason: str
    above: bool = True
    partly: Literal["any", "half", "never"] = "any"

    def __post_init__(self) -> None:
        _finite(self.limit, "Tally.limit")
        if self.partly not in ("any", "half", "never"):
            raise ValueError(f"Tally.partly must be 'any', 'half' or 'never', got {self.partly!r}")

    def judge(self, measured: Sequence[float]) -> str:
        values = [float(v) for v in measured]
        if not values:
            raise ValueError("Tally.judge needs at least one case, got none")
        if any(math.isnan(v) for v in values):
            return NOT_CHECKED
        passed = sum((v >= self.limit) if self.above else (v <= self.limit) for v in values)
        if passed == len(values):
            return AGREES
        if (self.partly == "any" and passed >= 1) or (self.partly == "half" and 2 * passed >= len(values)):
            return PARTLY
        return DIFFERS

    def describe(self, measure: str) -> str:
        word = "at least" if self.above else "at most"
        partial = {"any": "; partly when at least one is", "half": "; partly when at least half are",
                   "never": ""}[self.partly]
        return (f"agrees when every {measure} is {word} {self.limit:g}{_unit(self.unit)}{partial}; differs "
                f"otherwise ({self.reason})")


@dataclass(frozen=True)
class Untestable(Rule):
    """A claim our code can restate but not test independently (``reason`` says why); never "agrees"."""

    reason: str

    def judge(self, measured=None) -> str:
        return UNTESTABLE

    def describe(self, measure: str) -> str:
        return f"not independently testable: {self.reason}"


def _unit(unit: str) -> str:
    return f" {unit}" if unit else ""


@dataclass(frozen=True)
class Claim:
    """One of the paper's claims and its rule, written before the measurement.

    ``paper``: the paper's value as printed; ``measure``: what number of ours the rule is applied to.
    """

    claim: str
    paper: str
    measure: str
    rule: Rule

    @property
    def rule_text(self) -> str:
        return self.rule.describe(self.measure)


@dataclass(frozen=True)
class Finding:
    """A judged claim: a row of the report's claims table."""

    claim: str
    paper: str
    ours: str
    verdict: str
    rule: str
    note: str = ""


def judge(claim: Claim, measured, ours: str, note: str = "") -> Finding:
    """Apply the claim's rule to ``measured``; ``ours`` is how the report shows the measurement."""
    verdict = claim.rule.judge(measured)
    return Finding(claim.claim, claim.paper, ours, verdict, claim.rule_text, note)


def not_checked(claim: Claim, reason: str) -> Finding:
    """The finding of a claim whose measurement was skipped (``reason`` says why)."""
    return Finding(claim.claim, claim.paper, "—", NOT_CHECKED, claim.rule_text, reason)
