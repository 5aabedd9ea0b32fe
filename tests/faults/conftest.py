"""The session's fault flights: every selected test's `FaultCase` starts at once (a few
side by side, see runner.FlightPool), so the real-time waiting overlaps."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.faults.runner import FaultCase, FlightPool, warm_up

_SELECTED: list[FaultCase] = []


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "fault_case(case): the FaultCase this test checks")


@pytest.hookimpl(trylast=True)  # after -m/-k deselection: fly only the selected cases
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    _SELECTED.clear()
    for item in items:
        for marker in item.iter_markers("fault_case"):  # a test may compare several
            if marker.args[0] not in _SELECTED:
                _SELECTED.append(marker.args[0])


@pytest.fixture(scope="session")
def fault_flights(tmp_path_factory: pytest.TempPathFactory) -> Iterator[FlightPool]:
    root = tmp_path_factory.mktemp("faults")
    warm_up(root)
    pool = FlightPool(root)
    for case in _SELECTED:
        pool.submit(case)
    try:
        yield pool
    finally:
        pool.close()
