"""Hypothesis profiles of the fuzz targets, and the figures of a run.

``ci`` (the default) runs 200 cases per reader inside ``make test``; ``long`` runs 10,000 per reader
(``make fuzz``, or ``HYPOTHESIS_PROFILE=long``). Both are derandomized: a run draws the same cases every time,
and no example database is kept between runs.
"""

from __future__ import annotations

import os
import re
from collections import defaultdict
from pathlib import Path

import pytest
from _pytest.terminal import TerminalReporter
from hypothesis import HealthCheck, settings

from tests.fuzz.common import SECONDS, TALLY

_COMMON = {
    "derandomize": True,
    "database": None,
    "deadline": None,
    "print_blob": True,
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.large_base_example],
}
settings.register_profile("ci", max_examples=200, **_COMMON)  # type: ignore[arg-type]
settings.register_profile("long", max_examples=10_000, **_COMMON)  # type: ignore[arg-type]
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
TEST_SECONDS: defaultdict[str, float] = defaultdict(float)  # reader -> seconds of its tests, generation included


@pytest.fixture(scope="session")
def scratch(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder for the files the targets write, one file name per target, overwritten case by case."""
    return tmp_path_factory.mktemp("fuzz")


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    found = re.search(r"test_fuzz_(\w+)\.py", report.nodeid)
    if found and report.when == "call":
        TEST_SECONDS[found.group(1)] += report.duration


def pytest_terminal_summary(terminalreporter: TerminalReporter) -> None:
    """Cases per reader: read, refused with a Plan2PcdError, other exceptions, silent wrong reads, the time in
    the reader itself and the time of the reader's tests (generating and writing the cases too)."""
    if not TALLY:
        return
    out = terminalreporter
    out.section(f"fuzz figures (profile {settings().max_examples} examples per target)")
    out.write_line(f"{'reader':<10} {'cases':>7} {'read':>7} {'refused':>8} {'other exc.':>10} {'wrong reads':>11} "
                   f"{'multi-line':>10} {'reader s':>8} {'test s':>7}")  # fmt: skip
    for reader in sorted(TALLY):
        c = TALLY[reader]
        cases = c["read"] + c["refused"] + c["other exception"]
        out.write_line(f"{reader:<10} {cases:>7,} {c['read']:>7,} {c['refused']:>8,} {c['other exception']:>10,} "
                       f"{c['wrong read']:>11,} {c['multi-line message']:>10,} {SECONDS[reader]:>8.1f} "
                       f"{TEST_SECONDS[reader]:>7.1f}")  # fmt: skip
