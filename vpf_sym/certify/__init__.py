"""Certified gains: rigorous bounds over CasADi expressions.

- :mod:`~vpf_sym.certify.interval`, :mod:`~vpf_sym.certify.interval_elementary`: outward-rounded
  interval arithmetic on numpy arrays (a batch of boxes per call);
- :mod:`~vpf_sym.certify.sx_interval`: interval evaluation of an SX ``Function``'s instruction
  list, natural and centred (mean-value) forms;
- :mod:`~vpf_sym.certify.solve_form`: enclosures of terms with ``D(q)^-1`` by an interval
  inverse (preconditioned Krawczyk step) instead of symbolic pivots (joint-space robots);
- :mod:`~vpf_sym.certify.bnb`: interval branch-and-bound, rigorous bounds of a sup or inf;
- :mod:`~vpf_sym.certify.estimate`: lower estimates by sampling and multi-start IPOPT;
- :mod:`~vpf_sym.certify.conditions`, :mod:`~vpf_sym.certify.certify`: the BPPC/BLAC conditions
  in CasADi and :func:`certify`, which returns a :class:`Certificate`.
"""

from vpf_sym.certify.bnb import BoundResult, maximize, minimize
from vpf_sym.certify.certificate import Bound, Certificate, Condition
from vpf_sym.certify.certify import certify
from vpf_sym.certify.estimate import Estimate, optimize_sup, sample_sup
from vpf_sym.certify.interval import Interval
from vpf_sym.certify.sx_interval import (
    IntervalFunction,
    SXIntervalEvaluator,
    UnsupportedOperationError,
)

__all__ = [
    "Bound",
    "BoundResult",
    "Certificate",
    "Condition",
    "Estimate",
    "Interval",
    "IntervalFunction",
    "SXIntervalEvaluator",
    "UnsupportedOperationError",
    "certify",
    "maximize",
    "minimize",
    "optimize_sup",
    "sample_sup",
]
