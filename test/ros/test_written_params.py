"""The parameter files the offline tools write start the nodes: the controller and the plant,
real processes with ``--params-file`` (rcl's parser), report over DDS what was written, bit for
bit: ``rov identify BAG --write-params DIR`` (the identified model, Ψ̂(0), design-rule gains)
and ``rov tune ... --out DIR`` (the tuned gains)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from offline_bags import identification_bag

import harness
from rov_control.analysis.identification import (adaptive_identify, least_squares_identify,
                                                 read_identification_bag)
from rov_control.analysis.identification.deploy import best_result, design_reference
from rov_control.cli.main import main
from rov_control.core.design import design_gains
from rov_control.ros.param_files import read_parameter_file
from rov_sim.params import PARAM_NAMES


def test_identified_parameter_files_start_the_nodes(ros_session, probe, tmp_path: Path):
    bag = identification_bag(tmp_path / 'bag')
    out = tmp_path / 'params'
    assert main(['identify', str(bag), '--write-params', str(out)]) == 0
    data = read_identification_bag(bag)
    result = best_result([fit(data.tau, data.v, data.period, dof_names=data.dof_names)
                          for fit in (adaptive_identify, least_squares_identify)])
    psi = result.psi.copy()
    psi[:, 1:3] = np.maximum(psi[:, 1:3], 0.0)
    rule = design_gains(psi[:, 0], *design_reference(result.dof_names))
    expected = {'law': 'el', 'dof_names': list(result.dof_names),
                **{name: rule[name].tolist() for name in ('kp', 'kd', 'ki', 'epsilon')}}
    for p, name in enumerate(PARAM_NAMES):
        expected[f'model.{name}'] = psi[:, p].tolist()
        expected[f'psi_hat0.{name}'] = psi[:, p].tolist()
        expected[f'gamma.{name}'] = rule['gamma'][:, p].tolist()
    plant_expected = {name: psi[:, p].tolist() for p, name in enumerate(PARAM_NAMES)}
    ns = 'identified'
    with ros_session.graph('identified') as graph:
        controller = harness.node(graph, 'rov_control.ros.controller_node', name='controller',
                                  namespace=ns, params_files=[out / 'controller.yaml'])
        plant = harness.node(graph, 'rov_control.ros.plant_node', name='plant', namespace=ns,
                             params_files=[out / 'plant.yaml'])
        got = probe.get_parameters(f'/{ns}/controller', list(expected), timeout=30.0)
        got_plant = probe.get_parameters(f'/{ns}/plant', list(plant_expected), timeout=30.0)
        assert controller.returncode() is None, controller.output()
        assert plant.returncode() is None, plant.output()
    for (name, value), actual in zip(expected.items(), got):
        actual = actual if isinstance(actual, str) else list(actual)
        assert actual == value, name
    for (name, value), actual in zip(plant_expected.items(), got_plant):
        assert list(actual) == value, name


def test_tuned_parameter_file_starts_the_controller(ros_session, probe, tmp_path: Path):
    out = tmp_path / 'tuned'
    assert main(['tune', 'section4', '--law', 'eanl', '--quick', '--out', str(out)]) == 0
    written = read_parameter_file(out / 'controller.yaml', 'controller')
    assert written['law'] == 'eanl' and len(written['kp']) == 4
    names = ['law', 'kinematics', 'kp', 'kd', 'ki', 'epsilon',
             *(f'{s}.{p}' for s in ('gamma', 'model', 'psi_hat0') for p in PARAM_NAMES)]
    ns = 'tuned'
    with ros_session.graph('tuned') as graph:
        controller = harness.node(graph, 'rov_control.ros.controller_node', name='controller',
                                  namespace=ns, params_files=[out / 'controller.yaml'])
        got = probe.get_parameters(f'/{ns}/controller', names, timeout=30.0)
        assert controller.returncode() is None, controller.output()
    for name, actual in zip(names, got):
        assert (actual if isinstance(actual, str) else list(actual)) == written[name], name
