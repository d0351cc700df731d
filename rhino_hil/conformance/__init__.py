"""Conformance suite: tests any device against protocol/SPEC.md from the outside.

``rhino-hil conformance --port URL`` runs every check in :data:`CHECKS`
(:mod:`rhino_hil.conformance.checks`) against a real board or a virtual Rhino
and reports pass or fail per SPEC section with the observed values.
"""

from rhino_hil.conformance.checks import CHECKS, EXPECTED_FAILURES, CheckFailed, Context
from rhino_hil.conformance.link import RawLink, Received
from rhino_hil.conformance.report import CheckResult, Report
from rhino_hil.conformance.suite import run_conformance

__all__ = [
    "CHECKS",
    "EXPECTED_FAILURES",
    "CheckFailed",
    "CheckResult",
    "Context",
    "RawLink",
    "Received",
    "Report",
    "run_conformance",
]
