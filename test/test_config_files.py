"""The shipped parameter files are complete and valid: every parameter a node declares is listed
in its config/*.yaml (a user edits the file, not the source), every key in it is declared with
the declared type, and the pre-flight check of ``rov run`` accepts it, options included. The
model and gains they state are the one copies in code: Table 3 (rov_sim.params.TABLE3) and the
default gains (rov_control.core.defaults)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rov_control.core.laws import LAW_KEYS
from rov_control.ros.param_files import _node_parts, check_parameter_file, read_parameter_file
from rov_control.ros.params import Spec
from rov_sim.params import DOF_NAMES
from rov_sim.config_values import ConfigError

CONFIG = Path(__file__).resolve().parents[1] / 'config'

# Declared but deliberately not written as keys, each explained in a comment of the file:
# unbounded projection bounds (-inf/inf), and the inputs of the other reference types.
NOT_KEYS = {
    'controller': {f'safeguards.projection.{side}.{name}' for side in ('min', 'max')
                   for name in ('mass', 'quadratic_drag', 'linear_drag', 'buoyancy')},
    'reference': {'position', 'times', 'positions', 'file', 'radius', 'speed', 'depth', 'start',
                  'center', 'course', 'direction', 'laps', 'ramp', 'legs', 'leg_length',
                  'spacing', 'first_turn'},
    'plant': set(),
    'recorder': {'stop_after'},
    'autopilot': {'thruster_matrix'},
}
FILES = {'plant': 'jhu_rov.yaml', 'controller': 'controller.yaml',
         'reference': 'reference.yaml', 'recorder': 'recorder.yaml',
         'autopilot': 'autopilot.yaml'}
# rov run --autopilot's own files for the controller and the reference
ARDUSUB_FILES = {'controller': 'ardusub_controller.yaml', 'reference': 'ardusub_reference.yaml',
                 'autopilot': 'autopilot.yaml'}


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


@pytest.mark.parametrize('node', sorted(ARDUSUB_FILES))
def test_the_pre_flight_check_accepts_the_ardusub_files(node):
    check_parameter_file(node, CONFIG / ARDUSUB_FILES[node])


def test_the_pre_flight_check_refuses_a_bad_bridge_parameter(tmp_path):
    with pytest.raises(ConfigError, match=r'autopilot\.yaml: output: must be one of'):
        check_parameter_file('autopilot', CONFIG / 'autopilot.yaml', {'output': 'thrusters'})
    bad = tmp_path / 'autopilot.yaml'
    bad.write_text('/**/autopilot:\n  ros__parameters:\n'
                   '    pwm_channels: [1, 2, 3, 3, 5, 6, 7, 8]\n')
    with pytest.raises(ConfigError, match='pwm_channels: 8 distinct channels'):
        check_parameter_file('autopilot', bad)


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
    from rov_control.batch.scenario import scenarios_from_document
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


# --- one Table 3 and one set of default gains ---------------------------------------------------

def test_the_plant_file_states_table3() -> None:
    """config/jhu_rov.yaml holds rov_sim.params.TABLE3 (the one copy in code)."""
    from rov_sim.params import PARAM_NAMES, TABLE3
    values = read_parameter_file(CONFIG / 'jhu_rov.yaml', 'plant')
    assert values['dof_names'] == list(DOF_NAMES)
    for name in PARAM_NAMES:
        assert values[name] == list(TABLE3[name]), name


def test_the_controller_file_and_the_node_defaults_are_the_core_defaults() -> None:
    """config/controller.yaml and the node's declared defaults: k_p, k_d and max_thrust of
    rov_control.core.defaults, the model of EL/NL Table 3, Ψ̂(0) = 0, per DOF of dof_names.
    (ε, Γ and PID's k_i default to 0 in the node; the file sets example values of its own,
    k_i by the rule written next to it: (4/27) k_p.)"""
    from rov_control.core import defaults
    from rov_sim.params import PARAM_NAMES, TABLE3
    values = read_parameter_file(CONFIG / 'controller.yaml', 'controller')
    specs = declared('controller')
    expected = {'kp': list(defaults.KP), 'kd': list(defaults.KD),
                'max_thrust': [defaults.MAX_THRUST] * len(DOF_NAMES)}
    for name in PARAM_NAMES:
        expected[f'model.{name}'] = list(TABLE3[name])
        expected[f'psi_hat0.{name}'] = [0.0] * len(DOF_NAMES)
    for key, value in expected.items():
        assert values[key] == value, key
        assert specs[key].default == value, key
    for name in PARAM_NAMES:
        assert specs[f'gamma.{name}'].default == [0.0] * len(DOF_NAMES)
    assert specs['epsilon'].default == [0.0] * len(DOF_NAMES)
    assert specs['ki'].default == [0.0] * len(DOF_NAMES)
    # the file's k_i: (4/27) k_p (k_p ~ m: roots near -1/3, -1/3, -4/3 s^-1), 3 digits
    np.testing.assert_allclose(values['ki'], 4.0 / 27.0 * np.array(defaults.KP), rtol=2e-3)
    from rov_control.ros.controller_node import parameter_specs
    yaw = {spec.name: spec.default for spec in parameter_specs(['yaw', 'surge'])}
    assert yaw['kp'] == [defaults.KP[3], defaults.KP[0]]
    assert yaw['model.mass'] == [TABLE3['mass'][3], TABLE3['mass'][0]]


def assert_error_feedback_rule(doc: dict) -> tuple[dict, list[float]]:
    """A scenario on the plant of jhu_rov.yaml, all four DOFs, EL/NL on the plant and
    section4's error feedback k_p = m, k_d = 2 m from Table 3; (controller section, masses)."""
    from rov_sim.params import TABLE3
    assert doc['plant'] == 'jhu_rov.yaml' and doc['dofs'] == list(DOF_NAMES)
    ctl = doc['controller']
    mass = list(TABLE3['mass'])
    assert ctl['model'] == 'plant'
    assert ctl['kp'] == mass
    assert ctl['kd'] == [2.0 * m for m in mass]
    return ctl, mass


def test_the_section4_scenario_states_its_gains_from_table3() -> None:
    """config/scenarios/section4.yaml: the plant is config/jhu_rov.yaml (Table 3), EL/NL use
    it (``model: plant``), and its gains follow the rules written next to them from the masses
    of Table 3: k_p = m (1 s^-2), k_d = 2 m (1 s^-1), k_i = (4/27) m (1 s^-3, to the 4
    digits written), γ_b = k_p; the sweep runs the six laws and the PID baseline (7)."""
    from rov_control.core.yaml_io import load_yaml_file
    doc = load_yaml_file(CONFIG / 'scenarios' / 'section4.yaml')
    ctl, mass = assert_error_feedback_rule(doc)
    np.testing.assert_allclose(ctl['ki'], [4.0 / 27.0 * m for m in mass], rtol=5e-4)
    # the roots the comment states: -1/3, -1/3, -4/3 s^-1 (to the rounding of k_i)
    for m, ki in zip(mass, ctl['ki']):
        roots = np.sort(np.roots([m, 2.0 * m, m, ki]).real)
        np.testing.assert_allclose(roots, [-4.0 / 3.0, -1.0 / 3.0, -1.0 / 3.0], atol=0.01)
    assert doc['sweep'] == {'controller.law': list(LAW_KEYS)}
    assert ctl['gamma']['buoyancy'] == mass


def test_the_section4_gains_are_the_design_rule_in_code() -> None:
    """Every gain of section4.yaml is rov_control.core.design.design_gains (the one copy of the
    rule, which ``rov identify --write-params`` and ``rov tune`` use) of Table 3's masses and
    section4's reference, to the digits written (3 for Γ, 4 for k_i); k_p, k_d, ε exactly."""
    from rov_control.core.design import design_gains
    from rov_control.core.yaml_io import load_yaml_file
    from rov_sim.params import PARAM_NAMES, TABLE3
    doc = load_yaml_file(CONFIG / 'scenarios' / 'section4.yaml')
    ctl, ref = doc['controller'], doc['reference']
    rule = design_gains(TABLE3['mass'], ref['amplitude'], ref['period'])
    for name in ('kp', 'kd', 'epsilon'):
        assert ctl[name] == rule[name].tolist(), name
    np.testing.assert_allclose(ctl['ki'], rule['ki'], rtol=5e-4)
    for p, name in enumerate(PARAM_NAMES):
        np.testing.assert_allclose(ctl['gamma'][name], rule['gamma'][:, p], rtol=5e-3,
                                   err_msg=name)


# --- the tracks of issue 12 ---------------------------------------------------------------------

TRACK_SCENARIOS = ('circle', 'survey', 'diagonal')


@pytest.mark.parametrize('name', TRACK_SCENARIOS)
def test_the_track_scenarios_load_and_their_references_are_continuous(name: str) -> None:
    """config/scenarios/{circle,survey,diagonal}.yaml: six runs (one per law) on all four DOFs
    sharing one reference, continuous in x_d, v_d, vd' at every knot and at rest at both ends,
    whose v_d and vd' are the derivatives of x_d; the duration covers the track plus >= 30 s."""
    from reference_checks import assert_continuous, between, derivative_errors
    from rov_control.core.reference import Knots
    from rov_control.batch.scenario import load_scenarios
    runs = load_scenarios(CONFIG / 'scenarios' / f'{name}.yaml')
    assert [r.controller.laws[0].key for r in runs] == list(LAW_KEYS)
    ref = runs[0].reference
    assert isinstance(ref, Knots)
    for run in runs[1:]:
        for field in ('times', 'positions', 'velocities', 'accelerations'):
            np.testing.assert_array_equal(getattr(run.reference, field), getattr(ref, field))
    assert runs[0].dof_names == tuple(DOF_NAMES)
    assert_continuous(ref, ref.times)
    assert derivative_errors(ref, between(ref.times)).max() < 1e-8
    assert not ref.velocities[[0, -1]].any() and not ref.accelerations[[0, -1]].any()
    assert runs[0].duration >= ref.times[-1] + 30.0
    assert runs[0].control_period == 0.01 and runs[0].plant_substeps == 10
    offset = runs[0].initial_position - ref.positions[0]
    assert 0.0 < np.abs(offset).max() <= 0.5
    assert all(run.kinematics == 'body' and run.plant_axes == (0, 1, 3) for run in runs)


@pytest.mark.parametrize('name', TRACK_SCENARIOS)
def test_the_track_scenarios_state_section4s_gains_from_table3(name: str) -> None:
    """Their gains follow section4.yaml's rules from the masses of Table 3 (k_p = m 1 s^-2,
    k_d = 2 m 1 s^-1, γ_b = k_p), EL/NL use the plant, Ψ̂(0) = 0, and Γ and ε are section4's
    (reused, as the files say)."""
    from rov_control.core.yaml_io import load_yaml_file
    from rov_sim.params import PARAM_NAMES
    doc = load_yaml_file(CONFIG / 'scenarios' / f'{name}.yaml')
    section4 = load_yaml_file(CONFIG / 'scenarios' / 'section4.yaml')
    ctl, mass = assert_error_feedback_rule(doc)
    assert ctl['gamma']['buoyancy'] == mass
    assert ctl['gamma'] == section4['controller']['gamma']
    assert ctl['epsilon'] == section4['controller']['epsilon'] == [0.5] * 4
    assert ctl['psi_hat0'] == {p: [0.0] * 4 for p in PARAM_NAMES}
    assert doc['sweep'] == {'controller.law': list(LAW_KEYS)}


# --- the coupled vehicle of issue 26 ------------------------------------------------------------

def test_the_bluerov2_scenario_states_its_gains_from_the_vehicle() -> None:
    """config/scenarios/bluerov2_heavy.yaml: seven runs, one per law, whose gains are its rules
    from the vehicle's diagonal masses m = (M_RB + M_A)_jj: k_p = m ω_n², k_d = 2 m ω_n,
    k_i = (4/27) m ω_n³ and γ_b = k_p with ω_n = 1 rad/s on surge, sway, heave and yaw and
    4 rad/s on roll and pitch, which PD holds under every law; EL/NL believe the vehicle's
    diagonal terms; Ψ̂(0) = 0."""
    from rov_control.batch.vehicle_scenario import load_vehicle_scenarios

    runs = load_vehicle_scenarios(CONFIG / 'scenarios' / 'bluerov2_heavy.yaml')
    assert [r.label for r in runs] == list(LAW_KEYS)
    omega = np.array([1.0, 1.0, 1.0, 4.0, 4.0, 1.0])
    for run in runs:
        c, m = run.controller, run.model.psi[:, 0]
        np.testing.assert_allclose(c.kp, m * omega ** 2, rtol=1e-3)
        np.testing.assert_allclose(c.kd, 2.0 * m * omega, rtol=1e-3)
        np.testing.assert_allclose(c.ki, 4.0 / 27.0 * m * omega ** 3, rtol=2e-3)
        np.testing.assert_allclose(c.gamma[:, 3], c.kp)
        np.testing.assert_array_equal(c.model, run.model.psi)
        assert not c.psi_hat0.any()
        assert [law.key for law in c.laws[3:5]] == ['pd', 'pd']
    np.testing.assert_allclose(runs[0].model.psi[:, 0],
                               [19.86, 20.62, 32.18, 0.449, 0.365, 0.592], rtol=1e-12)
    assert runs[0].model.psi[2, 3] == pytest.approx(-(132.57 - 131.59))   # b = -(W - B)


def test_the_bluerov2_identification_track_follows_its_rule() -> None:
    """config/scenarios/bluerov2_identification.yaml: PD with bluerov2_heavy.yaml's gains along
    waypoints every 4 s at x_k,i = offset_i + A_i c[(k p_i) mod 8] (k >= 1; x_0 the start), the
    rule written in the file, so that every step differs from the DOF's last."""
    from rov_control.batch.vehicle_scenario import load_vehicle_scenarios
    from rov_control.core.yaml_io import load_yaml_file

    doc = load_yaml_file(CONFIG / 'scenarios' / 'bluerov2_identification.yaml')
    c = np.array([1, -0.5, -0.25, 0.75, -1, 0.5, 0.25, -0.75])
    amplitude, p, offset = [0.7, 1.2, 1.0, 0.5], [1, 3, 5, 7], [0.0, 0.0, 2.0, 0.0]
    positions = np.array(doc['reference']['positions'], dtype=float)
    expected = [[offset[i] + amplitude[i] * c[(k * p[i]) % 8] for i in range(4)]
                for k in range(1, len(positions))]
    np.testing.assert_allclose(positions[1:], expected, atol=1e-12)
    np.testing.assert_array_equal(positions[0], offset)
    assert doc['reference']['times'] == [4 * k for k in range(len(positions))]
    assert np.all(np.abs(np.diff(positions, axis=0)) > 0.1)
    (run,) = load_vehicle_scenarios(CONFIG / 'scenarios' / 'bluerov2_identification.yaml')
    (track, *_) = load_vehicle_scenarios(CONFIG / 'scenarios' / 'bluerov2_heavy.yaml')
    assert [law.key for law in run.controller.laws] == ['pd'] * 6
    np.testing.assert_array_equal(run.controller.kp, track.controller.kp)
    np.testing.assert_array_equal(run.controller.kd, track.controller.kd)
    assert run.duration >= doc['reference']['times'][-1]
