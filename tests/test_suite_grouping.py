"""`make test` spreads the suite over its processes: only tests that share one of the
suite's module- or session-scoped fixtures are tied to one process (conftest.py)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

COLLECT = """
import json, sys
from collections import Counter
import pytest

class Groups:
    def pytest_collection_finish(self, session):
        from tests.conftest import shared_fixture_groups
        sizes = Counter(shared_fixture_groups(session.items).values())
        self.report = {"items": len(session.items), "groups": sizes.most_common(3)}

plugin = Groups()
pytest.main(["--collect-only", "-q", "-p", "no:cacheprovider", "tests"], plugins=[plugin])
print(json.dumps(plugin.report))
"""


def test_no_group_of_tests_tied_to_one_process_holds_a_large_part_of_the_suite():
    run = subprocess.run(
        [sys.executable, "-c", COLLECT], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    report = json.loads(run.stdout.strip().splitlines()[-1])
    n = report["items"]
    assert n > 500, report
    biggest, size = report["groups"][0] if report["groups"] else ("-", 0)
    # an autouse session fixture counted as shared once put all the tests in one group:
    # one process ran the suite while the others idled (13 min instead of 6)
    assert size <= n // 10, f"{size} of {n} tests tied to one process by {biggest}"
