"""Results of a conformance run: one :class:`CheckResult` per check, as text, JSON and JUnit XML."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["CheckResult", "Report"]


@dataclass(slots=True)
class CheckResult:
    """The outcome of one check.

    Attributes
    ----------
    id
        Stable identifier, e.g. ``watchdog.trips``.
    section
        The SPEC.md section whose normative statement is checked.
    title
        The statement in words.
    passed
        Whether the device behaved as the statement requires.
    detail
        What was observed (values, timings), also when the check passed.
    duration_s
        Wall time the check took.
    """

    id: str
    section: str
    title: str
    passed: bool
    detail: str
    duration_s: float = 0.0


@dataclass(slots=True)
class Report:
    """All results of one run against one device."""

    port: str
    device: dict[str, Any] = field(default_factory=dict)
    checks: list[CheckResult] = field(default_factory=list)

    @property
    def passed(self) -> int:
        """Number of checks that passed."""
        return sum(1 for c in self.checks if c.passed)

    @property
    def failed(self) -> int:
        """Number of checks that failed."""
        return sum(1 for c in self.checks if not c.passed)

    @property
    def failed_ids(self) -> list[str]:
        """Identifiers of the failed checks, in run order."""
        return [c.id for c in self.checks if not c.passed]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary with ``passed``, ``failed`` and ``checks``."""
        return {
            "port": self.port,
            "device": self.device,
            "passed": self.passed,
            "failed": self.failed,
            "checks": [asdict(c) for c in self.checks],
        }

    def to_json(self) -> str:
        """The report as a JSON document."""
        return json.dumps(self.to_dict(), indent=2)

    def to_text(self) -> str:
        """A readable table: one line per check, then the totals."""
        lines = [f"conformance of {self.port}"]
        if self.device:
            lines.append(
                f"  device: {self.device.get('kind', '?')} serial {self.device.get('serial', '?')} "
                f"firmware {self.device.get('firmware', '?')} protocol {self.device.get('protocol', '?')}"
            )
        for c in self.checks:
            mark = "PASS" if c.passed else "FAIL"
            lines.append(f"  {mark}  §{c.section:<5} {c.id:<28} {c.detail}")
        lines.append(f"{self.passed} passed, {self.failed} failed")
        return "\n".join(lines)

    def to_junit(self) -> str:
        """The report as JUnit XML (one testcase per check, classname = spec section)."""
        suite = ET.Element(
            "testsuite",
            name="rhino-hil-conformance",
            tests=str(len(self.checks)),
            failures=str(self.failed),
            errors="0",
            time=f"{sum(c.duration_s for c in self.checks):.3f}",
        )
        for c in self.checks:
            case = ET.SubElement(
                suite, "testcase", classname=f"spec.{c.section}", name=c.id, time=f"{c.duration_s:.3f}"
            )
            if not c.passed:
                failure = ET.SubElement(case, "failure", message=c.title)
                failure.text = c.detail
            else:
                out = ET.SubElement(case, "system-out")
                out.text = c.detail
        return ET.tostring(suite, encoding="unicode", xml_declaration=True)
