"""The conformance suite passes against the honest virtual Rhino and fails exactly where a rule is broken."""

from __future__ import annotations

import json
import multiprocessing
import xml.etree.ElementTree as ET
from concurrent.futures import ProcessPoolExecutor

import pytest

from rhino_hil.cli import main
from rhino_hil.conformance import CHECKS, EXPECTED_FAILURES, Report, run_conformance
from virtual_rhino.violations import VIOLATIONS

RUNS = (None, *sorted(VIOLATIONS))


@pytest.fixture(scope="module")
def reports() -> dict[str | None, Report]:
    """One full run per device variant; they mostly wait on I/O, so four at a time, in processes
    (threads would share one GIL and delay each other's arrival stamps, which the clock checks read)."""
    with ProcessPoolExecutor(max_workers=4, mp_context=multiprocessing.get_context("spawn")) as pool:
        return dict(zip(RUNS, pool.map(one, RUNS), strict=True))


def one(violation: str | None) -> Report:
    """A full conformance run against a virtual Rhino breaking ``violation`` (None: honest)."""
    url = "spawn:?seed=3" + (f"&violate={violation}" if violation else "")
    return run_conformance(url)


def _failures(report: Report) -> str:
    return "\n".join(f"{c.id}: {c.detail}" for c in report.checks if not c.passed)


def test_every_violation_has_its_expected_failures() -> None:
    assert set(EXPECTED_FAILURES) == set(VIOLATIONS)
    ids = {c.id for c in CHECKS}
    for expected in EXPECTED_FAILURES.values():
        assert expected <= ids


def test_honest_device_passes_every_check(reports: dict[str | None, Report]) -> None:
    report = reports[None]
    assert len(report.checks) == len(CHECKS)
    assert report.failed == 0, _failures(report)


@pytest.mark.parametrize("violation", sorted(VIOLATIONS))
def test_violation_fails_exactly_its_checks(reports: dict[str | None, Report], violation: str) -> None:
    report = reports[violation]
    assert len(report.checks) == len(CHECKS)
    assert set(report.failed_ids) == EXPECTED_FAILURES[violation], _failures(report)


def test_each_check_names_its_spec_section(reports: dict[str | None, Report]) -> None:
    with open("protocol/SPEC.md", encoding="utf-8") as fh:
        spec = fh.read()
    for c in reports[None].checks:
        major = c.section.split(".")[0]
        assert f"## {major}." in spec, c
        assert c.detail, f"{c.id} reported no observation"


def test_report_json_and_junit(reports: dict[str | None, Report]) -> None:
    report = reports["clamp"]
    data = json.loads(report.to_json())
    assert data["passed"] == report.passed and data["failed"] == 1
    assert {"id", "section", "passed", "detail"} <= set(data["checks"][0])
    suite = ET.fromstring(report.to_junit())
    assert suite.get("tests") == str(len(CHECKS)) and suite.get("failures") == "1"
    failed = [tc.get("name") for tc in suite.iter("testcase") if tc.find("failure") is not None]
    assert failed == ["set_voltages.clamp"]
    assert "1 failed" in report.to_text()


def test_cli_exit_code_and_json(tmp_path: pytest.TempPathFactory, capsys: pytest.CaptureFixture[str]) -> None:
    junit = tmp_path / "conf.xml"  # type: ignore[operator]
    code = main(
        [
            "conformance",
            "--port",
            "spawn:?seed=4&violate=stale",
            "--only",
            "set_voltages",
            "--json",
            "--junit",
            str(junit),
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert code == 1
    assert [c["id"] for c in out["checks"] if not c["passed"]] == ["set_voltages.stale"]
    assert ET.parse(junit).getroot().get("failures") == "1"
    assert main(["conformance", "--port", "spawn:?seed=4", "--only", "ping"]) == 0
