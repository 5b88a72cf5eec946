"""Safety specification: per body part, contact allowed or to be avoided, and d_min.

The paper's default (its Fig. safety_specification): the right forearm and right hand may come
close (they do the insertion); every other part is avoided with d_min = 0.35 m. A left-handed
worker gets the mirror image (`SafetySpec.default("left")`, `spec.mirrored()`).

A spec is a frozen, validated `proact.config.Config`, loadable from YAML::

    # my_spec.yaml: parts not listed get `default_rule` (avoided, d_min 0.35 m)
    default_rule: {avoid: true, d_min: 0.35}
    rules:
      r_forearm: {avoid: false, max_approach_speed: 1.1}
      r_hand: {avoid: false}
      head: {avoid: true, d_min: 0.5}

    spec = SafetySpec.from_yaml("my_spec.yaml")

Unknown part names, a bad `d_min` or speed raise `ConfigError` naming the file and the key.

Approach-speed cap of allowed parts (`PartRule.max_approach_speed` [m/s]): contact with an allowed
part is permitted, but the robot should then approach it no faster than a transient contact can
tolerate. The defaults follow the transient-contact model of ISO/TS 15066:2016, Annex A
(eq. A.6, v_rel,max = F_max / sqrt(mu k), with the reduced mass mu = (1/m_H + 1/m_R)^-1):

- hand (Table A.2 "hands and fingers"): quasi-static force 140 N, transient limit 2 x 140 =
  280 N; effective spring constant k = 75 N/mm; effective body mass m_H = 0.6 kg (Table A.3).
  Taking the conservative limit m_R -> inf (mu = m_H, the largest mu and so the lowest speed):
  v = 280 / sqrt(0.6 * 75e3) = 1.32 m/s.  -> `HAND_MAX_APPROACH_SPEED = 1.3`
- forearm ("lower arm and wrist"): 160 N quasi-static, 320 N transient; k = 40 N/mm;
  m_H = 2 kg: v = 320 / sqrt(2 * 40e3) = 1.13 m/s.  -> `FOREARM_MAX_APPROACH_SPEED = 1.1`

These are force-based figures; the pressure limits of Table A.2 can be lower for sharp
contact geometry, which the container's rounded edges are assumed to avoid. Avoided parts have no
speed cap (`None`): the robot must not come within d_min of them at all.

Per-part safety index (`PartRule.lam` [s]): an avoided part may carry its own lambda of the
safety index phi = d_min^2 - D^2 - lambda Ddot (None: the filter's `lam`). A part that moves
faster needs the index to act earlier (`proact.control.separation.retreat_lambda`): the free
hand (envelope 2 m/s) more than the head (1 m/s), while the working hand, allowed, has no index
at all and so never holds the container away from an insertion. The scenario sets them
(`proact.sim.scenario.SafetyConfig.part_lam`); the paper's spec has none.

Speed-squared term (`PartRule.kappa` [s^2]): the index of an avoided part may also grow with the
square of its approach speed, phi = d_min^2 - D^2 - lambda Ddot + kappa max(-Ddot, 0)^2, so it
turns positive at D^2 = d_min^2 + lambda v + kappa v^2 for a closing speed v: the room a robot
needs to retreat from a part that keeps coming grows with v^2 (`retreat_lambda`), while a slow
lean-in toward the held container (v ~0.3 m/s) is barely affected. None (or 0): the paper's
index. (`proact.sim.scenario.SafetyConfig.part_kappa`.)

Speed margin (`PartRule.margin_time` [s], `margin_deadband` [m/s]): the index's d_min of an
avoided part may grow with the part's own estimated speed toward the arm v_n,
d_min + margin_time max(v_n - margin_deadband, 0) (`proact.control.separation.speed_margin`:
the estimate's lag and the person's travel while the arm reacts grow with v_n, Z_d + S_h of
ISO/TS 15066), so a part that is still or moves slowly near the arm costs nothing. None: the
paper's index. (`proact.sim.scenario.SafetyConfig.part_margin_time`.)

Speed envelope (`PartRule.speed` [m/s]): the fastest the part is modelled to move, the envelope
the safety layer is stated for (`proact.human.adversary`: `BODY_SPEED`, `HAND_SPEED`). The
paper's spec (`SafetySpec.default`) gives the body (head, torso, upper arms) 1.0 m/s and the
forearms and hands 2.0 m/s (ISO 13855's hand/arm approach speed, the perception filter's
`v_max`); accelerations up to 25 m/s^2 (the perception filter's `a_max`) are covered by the
estimate's bounds. Robust SSA's "do not close in" rows use it per part
(`RobustSSAConfig.part_envelope`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from proact.config import Config, load_config
from proact.errors import ConfigError
from proact.human.body import PARTS

__all__ = [
    "BODY_SPEED",
    "DEFAULT_D_MIN",
    "FOREARM_MAX_APPROACH_SPEED",
    "HAND_MAX_APPROACH_SPEED",
    "LIMB_SPEED",
    "PartRule",
    "SafetySpec",
    "mirror_part",
    "part_speed",
]

DEFAULT_D_MIN = 0.35  # [m] the paper's safety margin
HAND_MAX_APPROACH_SPEED = 1.3  # [m/s] ISO/TS 15066 transient contact, hand (see module docstring)
FOREARM_MAX_APPROACH_SPEED = 1.1  # [m/s] same, lower arm
BODY_SPEED = 1.0  # [m/s] speed envelope of the head, trunk and upper arms (module docstring)
LIMB_SPEED = 2.0  # [m/s] speed envelope of the forearms and hands


class PartRule(Config):
    """Rule for one body part: `avoid` it (keep >= `d_min` [m]) or allow contact.

    `max_approach_speed` [m/s] caps the robot's approach speed toward an allowed part; it must be
    None for an avoided part. `lam` [s] is the safety index's lambda for this (avoided) part
    (None: the filter's own); it must be None for an allowed part (module docstring).
    """

    avoid: bool
    d_min: float = Field(DEFAULT_D_MIN, gt=0.0, le=2.0)  # [m]
    max_approach_speed: float | None = Field(None, gt=0.0, le=5.0)  # [m/s]
    lam: float | None = Field(None, ge=0.0, le=2.0)  # [s] this part's lambda (None: the filter's)
    kappa: float | None = Field(None, ge=0.0, le=5.0)  # [s^2] speed-squared term (None: none)
    speed: float | None = Field(None, gt=0.0, le=5.0)  # [m/s] the part's speed envelope
    # [s] the speed margin's time (`proact.control.separation.speed_margin`): the index's
    # d_min grows by margin_time x max(v_n - margin_deadband, 0), v_n [m/s] the part's
    # estimated speed toward the arm (None: no speed margin)
    margin_time: float | None = Field(None, ge=0.0, le=1.0)
    margin_deadband: float = Field(0.0, ge=0.0, le=2.0)  # [m/s]

    @model_validator(mode="after")
    def _speed_only_for_allowed(self) -> PartRule:
        if self.avoid and self.max_approach_speed is not None:
            raise ValueError(
                "max_approach_speed applies only to parts where contact is allowed (avoid: false)"
            )
        if not self.avoid and (
            self.lam is not None or self.kappa is not None or self.margin_time is not None
        ):
            raise ValueError("lam, kappa and margin_time apply only to avoided parts (avoid: true)")
        return self


def mirror_part(part: str) -> str:
    """The same part on the other side: ``"r_hand" -> "l_hand"``; head and torso unchanged."""
    if part.startswith("r_"):
        return "l_" + part[2:]
    if part.startswith("l_"):
        return "r_" + part[2:]
    return part


def part_speed(part: str) -> float:
    """[m/s] the speed envelope of `part` in the paper's spec (module docstring): hands and
    forearms `LIMB_SPEED`, the rest `BODY_SPEED`."""
    return LIMB_SPEED if part.endswith(("_hand", "_forearm")) else BODY_SPEED


def _paper_rules() -> dict[str, PartRule]:
    allowed = {
        "r_forearm": PartRule(
            avoid=False, max_approach_speed=FOREARM_MAX_APPROACH_SPEED, speed=LIMB_SPEED
        ),
        "r_hand": PartRule(
            avoid=False, max_approach_speed=HAND_MAX_APPROACH_SPEED, speed=LIMB_SPEED
        ),
    }
    return {p: allowed.get(p, PartRule(avoid=True, speed=part_speed(p))) for p in PARTS}


class SafetySpec(Config):
    """Per-part rules; `avoided_parts` are the ones the safety controller constrains.

    `rules` maps part names (from `proact.human.body.PARTS`) to `PartRule`; parts it leaves out
    get `default_rule` (avoided unless the default says otherwise), so after construction `rules`
    covers every part.
    """

    rules: dict[str, PartRule] = Field(default_factory=_paper_rules)
    default_rule: PartRule = PartRule(avoid=True)
    handedness: Literal["right", "left"] = "right"  # which hand inserts (informational)

    @field_validator("rules", mode="before")
    @classmethod
    def _known_parts(cls, value: object) -> object:
        if isinstance(value, dict):
            unknown = sorted(str(k) for k in value if k not in PARTS)
            if unknown:
                raise ValueError(f"unknown body part(s) {unknown}; parts are {list(PARTS)}")
        return value

    @model_validator(mode="after")
    def _fill_missing_parts(self) -> SafetySpec:
        if set(self.rules) != set(PARTS):
            full = {p: self.rules.get(p, self.default_rule) for p in PARTS}
            object.__setattr__(self, "rules", full)
        return self

    @property
    def avoided_parts(self) -> tuple[str, ...]:
        """Parts the robot must keep at least `d_min(part)` away from, in `PARTS` order."""
        return tuple(p for p in PARTS if self.rules[p].avoid)

    @property
    def allowed_parts(self) -> tuple[str, ...]:
        """Parts that may come close (contact allowed), in `PARTS` order."""
        return tuple(p for p in PARTS if not self.rules[p].avoid)

    def rule(self, part: str) -> PartRule:
        """The rule of `part`; an unknown name raises `ConfigError`."""
        try:
            return self.rules[part]
        except KeyError:
            raise ConfigError(
                f"SafetySpec: unknown body part {part!r}; parts are {PARTS}"
            ) from None

    def d_min(self, part: str) -> float:
        """Minimum distance [m] to keep from `part`."""
        return self.rule(part).d_min

    def lam(self, part: str) -> float | None:
        """The safety index's lambda [s] for avoided `part`; None: the filter's own."""
        return self.rule(part).lam

    def max_approach_speed(self, part: str) -> float | None:
        """Approach-speed cap [m/s] toward an allowed `part`; None for avoided parts."""
        return self.rule(part).max_approach_speed

    @classmethod
    def default(cls, handedness: str = "right") -> SafetySpec:
        """The paper's specification for a right-handed worker, or its mirror image."""
        if handedness not in ("right", "left"):
            raise ConfigError(
                f"SafetySpec: handedness must be 'right' or 'left', got {handedness!r}"
            )
        spec = cls()
        return spec if handedness == "right" else spec.mirrored()

    def mirrored(self) -> SafetySpec:
        """Left and right swapped (for a worker who inserts with the other hand)."""
        return SafetySpec(
            rules={mirror_part(p): r for p, r in self.rules.items()},
            default_rule=self.default_rule,
            handedness="left" if self.handedness == "right" else "right",
        )

    @classmethod
    def from_yaml(cls, path: str | Path) -> SafetySpec:
        """Load and validate a spec file; faults raise `ConfigError` naming file and key."""
        return load_config(path, cls)
