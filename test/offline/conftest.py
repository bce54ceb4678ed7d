"""Shared fixtures: a short simulated run of each law, written as bags."""

from __future__ import annotations

from pathlib import Path

from offline_bags import LAWS, SCENARIO
import pytest

from rov_control.bag.export import write_simulation_bags
from rov_control.sim.scenario import load_scenarios_text
from rov_control.sim.simulator import simulate, SimulationResult


@pytest.fixture(scope='session')
def simulation() -> SimulationResult:
    return simulate(load_scenarios_text(SCENARIO, laws=list(LAWS)))


@pytest.fixture(scope='session')
def law_bags(simulation: SimulationResult, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One bag per law (controller/error present), as ``rov simulate`` writes them."""
    out = tmp_path_factory.mktemp('bags')
    write_simulation_bags(simulation, out)
    return out
