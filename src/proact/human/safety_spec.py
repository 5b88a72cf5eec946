"""Safety specification: per body part, contact allowed or to be avoided, and d_min.

The paper's default: the right forearm and right hand may come close (they do the insertion);
every other part is avoided with d_min = 0.35 m. A left-handed worker gets the mirror image.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from proact.errors import ConfigError
from proact.human.body import PARTS

__all__ = ["PartRule", "SafetySpec"]


@dataclass(frozen=True)
class PartRule:
    """Rule for one body part: `avoid` it (keep >= d_min [m]) or allow contact."""

    avoid: bool
    d_min: float = 0.35  # [m]


def _default_rules() -> dict[str, PartRule]:
    allowed = {"r_forearm", "r_hand"}
    return {p: PartRule(avoid=p not in allowed) for p in PARTS}


@dataclass(frozen=True)
class SafetySpec:
    """Per-part rules; `avoided_parts` are the ones the safety controller constrains."""

    rules: dict[str, PartRule] = field(default_factory=_default_rules)

    def __post_init__(self) -> None:
        unknown = set(self.rules) - set(PARTS)
        if unknown:
            raise ConfigError(f"SafetySpec: unknown body parts {sorted(unknown)}; parts: {PARTS}")

    @property
    def avoided_parts(self) -> tuple[str, ...]:
        return tuple(p for p in PARTS if p in self.rules and self.rules[p].avoid)

    @property
    def allowed_parts(self) -> tuple[str, ...]:
        return tuple(p for p in PARTS if p in self.rules and not self.rules[p].avoid)

    def d_min(self, part: str) -> float:
        return self.rules[part].d_min

    @classmethod
    def default(cls, handedness: str = "right") -> SafetySpec:
        """The paper's specification for a right-handed worker, or its mirror image."""
        spec = cls()
        return spec if handedness == "right" else spec.mirrored()

    def mirrored(self) -> SafetySpec:
        """Left and right swapped (for a worker who inserts with the other hand)."""

        def swap(p: str) -> str:
            return "l_" + p[2:] if p.startswith("r_") else "r_" + p[2:] if p.startswith("l_") else p

        return SafetySpec({swap(p): r for p, r in self.rules.items()})
