"""The certificate: bounds three ways, conditions with PASS/FAIL, gains; JSON round trip."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field

__all__ = ["Bound", "Certificate", "Condition"]


def _num(x):
    """JSON-safe float (inf/nan as strings)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else str(x)


def _float(x):
    return None if x is None else float(x)


@dataclass(frozen=True)
class Bound:
    """One quantity bounded three ways over its set.

    Attributes:
        quantity: what is bounded, e.g. "sup (-phi_n)_+".
        sense: "max" (a sup) or "min" (an inf).
        rigorous: interval branch-and-bound bound, valid for every state of the set.
        optimized: best value found by multi-start IPOPT (a feasible state).
        sampled: best value over quasi-random samples.
        gap: ``|rigorous - best found| / max(|rigorous|, |best found|)``.
        worst_state: the state of the best value found: ``{"q": [...], "v": [...]}``.
        converged: branch-and-bound reached its requested gap.
        boxes: boxes explored; time: wall time of the three methods [s].
    """

    quantity: str
    sense: str
    rigorous: float
    optimized: float
    sampled: float
    gap: float
    worst_state: dict | None
    converged: bool
    boxes: int
    time: float

    def to_dict(self) -> dict:
        d = asdict(self)
        for k in ("rigorous", "optimized", "sampled", "gap"):
            d[k] = _num(d[k])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Bound:
        d = dict(d)
        for k in ("rigorous", "optimized", "sampled", "gap"):
            d[k] = _float(d[k])
        return cls(**d)


@dataclass(frozen=True)
class Condition:
    """One checked inequality ``value >= required`` (or ``> 0``).

    Attributes:
        name: the condition with its equation, e.g. "[8a] alpha1' >= sup(-phi_n)_+ / inf m".
        obstacle: the obstacle it belongs to.
        required: the rigorous threshold.
        value: the gain (or the rigorous inf, for sign conditions) checked against it.
        margin: ``value / required - 1`` (or ``value - required`` for sign conditions, where
            ``required`` is 0).
        passed: ``value >= required`` (strict where the condition is strict).
        method: how ``required`` was obtained.
        detail: the bounds it was built from.
    """

    name: str
    obstacle: str
    required: float
    value: float
    margin: float
    passed: bool
    method: str = "interval branch-and-bound"
    detail: str = ""

    def to_dict(self) -> dict:
        d = asdict(self)
        for k in ("required", "value", "margin"):
            d[k] = _num(d[k])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Condition:
        d = dict(d)
        for k in ("required", "value", "margin"):
            d[k] = _float(d[k])
        return cls(**d)


@dataclass(frozen=True)
class Certificate:
    """Outcome of :func:`vpf_sym.certify.certify`.

    Attributes:
        scenario: scenario name.
        gains: per obstacle, the gains checked (``alpha1``, ``c_qdot``, ``alpha2``, ``v_sat``,
            ``d_c``, and ``alpha1_eps`` when they select the pointwise ``alpha1'`` of MATH.md
            §4, whose cap is then ``alpha1``), ready for the controller
            (``steering.gains = "certified"``).
        bounds: per obstacle, per quantity, the :class:`Bound`.
        conditions: every :class:`Condition` checked.
        declared_speed: per obstacle, the declared speed bound ``v_bar`` [field units/s] (an
            assumption) and where it came from.
        speed_check: the simulation check of the declared speeds (``max_speed_seen`` in the
            band per obstacle, ``ok``), or None when not run.
        margin: the relative margin of the chosen gains.
        time: wall time [s].
    """

    scenario: str
    gains: dict[str, dict[str, float]]
    bounds: dict[str, dict[str, Bound]]
    conditions: list[Condition]
    declared_speed: dict[str, dict]
    speed_check: dict | None
    margin: float
    time: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def void(self) -> bool:
        """The declared speed bound was exceeded in simulation: the certificate says nothing."""
        return bool(self.speed_check is not None and not self.speed_check.get("ok", True))

    @property
    def passed(self) -> bool:
        """Every condition passed and the certificate is not void."""
        return all(c.passed for c in self.conditions) and not self.void

    @property
    def failures(self) -> list[Condition]:
        """The conditions that failed."""
        return [c for c in self.conditions if not c.passed]

    def to_dict(self) -> dict:
        return {
            "scenario": self.scenario,
            "passed": self.passed,
            "void": self.void,
            "margin": self.margin,
            "time": self.time,
            "gains": self.gains,
            "declared_speed": self.declared_speed,
            "speed_check": self.speed_check,
            "conditions": [c.to_dict() for c in self.conditions],
            "bounds": {o: {k: b.to_dict() for k, b in bs.items()} for o, bs in self.bounds.items()},
            "notes": list(self.notes),
        }

    def to_json(self, indent: int | None = 2) -> str:
        """JSON text (``inf``/``nan`` as strings); inverse of :meth:`from_json`."""
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_json(cls, text: str) -> Certificate:
        """Rebuild a certificate from :meth:`to_json` output."""
        d = json.loads(text)
        return cls(
            scenario=d["scenario"],
            gains={o: {k: float(v) for k, v in g.items()} for o, g in d["gains"].items()},
            bounds={o: {k: Bound.from_dict(b) for k, b in bs.items()}
                    for o, bs in d["bounds"].items()},
            conditions=[Condition.from_dict(c) for c in d["conditions"]],
            declared_speed=d["declared_speed"],
            speed_check=d["speed_check"],
            margin=float(d["margin"]),
            time=float(d.get("time", 0.0)),
            notes=list(d.get("notes", [])),
        )
