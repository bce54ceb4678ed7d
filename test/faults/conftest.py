"""Fault-injection suite: fixtures (the node-test harness) and the one-line summary.

Every test injects one fault on real processes and records it in the session's
:class:`Ledger`: injected, survived (the test's assertions held), messages lost (as the test
defines and measures them). At the end of the session one line is printed:
``faults injected: N, survived: M, messages lost: K``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
import sys
from typing import Iterator

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'ros'))

import harness  # noqa: E402

SCENARIO = Path(__file__).resolve().parents[1] / 'ros' / 'scenario_surge.yaml'


@dataclass
class Fault:
    name: str
    survived: bool = False
    lost: int = 0


@dataclass
class Ledger:
    faults: list[Fault] = field(default_factory=list)

    def inject(self, name: str) -> Fault:
        fault = Fault(name)
        self.faults.append(fault)
        return fault

    def line(self) -> str:
        return (f'faults injected: {len(self.faults)}, '
                f'survived: {sum(f.survived for f in self.faults)}, '
                f'messages lost: {sum(f.lost for f in self.faults)}')


LEDGER = Ledger()


@pytest.fixture(scope='session')
def ros_session(tmp_path_factory: pytest.TempPathFactory) -> Iterator[harness.Session]:
    with harness.running_session(tmp_path_factory.mktemp('faults')) as session:
        yield session


@pytest.fixture
def probe(ros_session: harness.Session) -> Iterator[harness.Probe]:
    with harness.Probe('fault_probe') as node:
        yield node


@pytest.fixture
def ledger() -> Ledger:
    return LEDGER


@pytest.hookimpl(trylast=True)
def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    if LEDGER.faults:
        terminalreporter.write_line(LEDGER.line())
