"""The shipped parameter files are complete and valid: every parameter a node declares is listed
in its config/*.yaml (a user edits the file, not the source), every key in it is declared with
the declared type, and the pre-flight check of ``rov run`` accepts it, options included."""

from __future__ import annotations

from pathlib import Path

import pytest

from rov_control.ros.param_files import _node_parts, check_parameter_file, read_parameter_file
from rov_control.ros.params import Spec
from rov_sim.params import DOF_NAMES
from rov_sim.validation import ConfigError

CONFIG = Path(__file__).resolve().parents[1] / 'config'

# Declared but deliberately not written as keys, each explained in a comment of the file:
# unbounded projection bounds (-inf/inf), and the inputs of the other reference types.
NOT_KEYS = {
    'controller': {f'safeguards.projection.{side}.{name}' for side in ('min', 'max')
                   for name in ('mass', 'quadratic_drag', 'linear_drag', 'buoyancy')},
    'reference': {'position', 'times', 'positions', 'file'},
    'plant': set(),
    'recorder': {'stop_after'},
}
FILES = {'plant': 'jhu_rov.yaml', 'controller': 'controller.yaml',
         'reference': 'reference.yaml', 'recorder': 'recorder.yaml'}


def declared(node: str) -> dict[str, Spec]:
    if node == 'recorder':
        from rov_control.ros.recorder_node import parameter_specs
        specs = parameter_specs()
    else:
        specs_of, _, by_names = _node_parts(node)
        specs = specs_of(list(DOF_NAMES) if by_names else len(DOF_NAMES))
    return {spec.name: spec for spec in specs}


def expected_type(spec: Spec) -> type:
    default = spec.default
    if isinstance(default, (list, tuple)):
        return spec.element or type(default[0])
    return type(default)


@pytest.mark.parametrize('node', sorted(FILES))
def test_every_declared_parameter_is_in_the_file(node):
    values = read_parameter_file(CONFIG / FILES[node], node)
    missing = sorted(set(declared(node)) - set(values) - NOT_KEYS[node])
    assert not missing, f'{FILES[node]} does not list {missing}'
    comments = ' '.join(line.split('#', 1)[1] for line in
                        (CONFIG / FILES[node]).read_text().splitlines() if '#' in line)
    for name in NOT_KEYS[node]:                # explained in a comment instead
        assert name.split('.')[-1] in comments or name.split('.')[1] in comments, name


@pytest.mark.parametrize('node', sorted(FILES))
def test_every_key_in_the_file_is_declared_with_its_type(node):
    specs = declared(node)
    for name, value in read_parameter_file(CONFIG / FILES[node], node).items():
        if name == 'dof_names':
            assert value == list(DOF_NAMES)
            continue
        assert name in specs, f'{FILES[node]}: {name} is not a parameter of {node}'
        kind = expected_type(specs[name])
        items = value if isinstance(value, list) else [value]
        assert all(type(item) is kind for item in items), (name, value, kind)


@pytest.mark.parametrize('node', ['plant', 'controller', 'reference'])
def test_the_pre_flight_check_accepts_the_shipped_file(node):
    check_parameter_file(node, CONFIG / FILES[node])


def test_the_pre_flight_check_validates_option_parameters(tmp_path):
    """Options (safeguards, thrusters) in a parameter file are parameters, checked like any."""
    good = tmp_path / 'controller.yaml'
    good.write_text('/**/controller:\n  ros__parameters:\n    safeguards:\n'
                    '      sigma: [0.1, 0.1, 0.1, 0.1]\n      freeze_when_saturated: true\n'
                    '      thrust_limit: [500.0, 500.0, 500.0, 100.0]\n')
    check_parameter_file('controller', good)
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**/controller:\n  ros__parameters:\n    safeguards:\n'
                   '      sigma: [-0.1, 0.1, 0.1, 0.1]\n')
    with pytest.raises(ConfigError, match=r'bad\.yaml: safeguards\.sigma\[0\]: must be >= 0'):
        check_parameter_file('controller', bad)
    plant = tmp_path / 'plant.yaml'
    plant.write_text('/**/plant:\n  ros__parameters:\n    thrust_limit: [100, 100, 100, 100]\n')
    with pytest.raises(ConfigError, match='thrust_limit: must be a list of float'):
        check_parameter_file('plant', plant)


def test_a_scenario_refuses_plant_options_it_would_not_read(tmp_path):
    """The plant node reads thrust_limit from its file; a scenario takes options from its own
    sections, so a plant file with options on is refused rather than silently run without."""
    from rov_control.sim.scenario import scenarios_from_document
    from rov_control.core.yaml_io import load_yaml_file
    doc = load_yaml_file(CONFIG / 'scenarios' / 'section4.yaml')
    text = (CONFIG / 'jhu_rov.yaml').read_text()
    assert scenarios_from_document({**doc, 'plant': str(CONFIG / 'jhu_rov.yaml')})
    limited = tmp_path / 'limited.yaml'
    limited.write_text(text.replace('thrust_limit: [0.0, 0.0, 0.0, 0.0]',
                                    'thrust_limit: [50.0, 50.0, 50.0, 5.0]'))
    refused = r'limited\.yaml: thrust_limit\): plant options are not read'
    with pytest.raises(ConfigError, match=refused):
        scenarios_from_document({**doc, 'plant': str(limited)})
