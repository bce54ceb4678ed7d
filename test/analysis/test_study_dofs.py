"""``rov study --dofs`` selects the DOFs of every per-DOF section, the options included."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from rov_control.analysis.study import StudyError, study_scenarios, StudyOptions
from rov_control.core.yaml_io import load_yaml_file

CONFIG = Path(__file__).resolve().parents[2] / 'config'


def scenario_with_options(tmp: Path) -> Path:
    doc = load_yaml_file(CONFIG / 'scenarios' / 'section4.yaml')
    doc['plant'] = str(CONFIG / 'jhu_rov.yaml')
    doc['thrusters'] = {'limit': [500.0, 600.0, 700.0, 80.0]}
    doc['sensing'] = {'position_noise': [0.01, 0.02, 0.03, 0.04], 'delay_steps': 1}
    doc['safeguards'] = {'sigma': [0.1, 0.2, 0.3, 0.4], 'freeze_when_saturated': True}
    path = tmp / 'with_options.yaml'
    path.write_text(yaml.safe_dump(doc))
    return path


def test_dofs_subset_the_option_sections(tmp_path):
    path = scenario_with_options(tmp_path)
    (whole,) = study_scenarios(StudyOptions(scenario=path, laws=('anl',)))
    (part,) = study_scenarios(StudyOptions(scenario=path, laws=('anl',), dofs=('yaw', 'sway')))
    assert part.dof_names == ('yaw', 'sway')
    pick = [whole.dof_names.index(d) for d in part.dof_names]
    np.testing.assert_array_equal(part.options.thrusters.limit,
                                  whole.options.thrusters.limit[pick])
    np.testing.assert_array_equal(part.options.sensing.position_noise,
                                  whole.options.sensing.position_noise[pick])
    np.testing.assert_array_equal(part.options.safeguards.sigma,
                                  whole.options.safeguards.sigma[pick])
    assert part.options.sensing.delay_steps == whole.options.sensing.delay_steps == 1
    np.testing.assert_array_equal(part.plant.mass, whole.plant.mass[pick])


def test_unknown_dof_is_refused(tmp_path):
    with pytest.raises(StudyError, match="--dofs: unknown DOF 'roll'"):
        study_scenarios(StudyOptions(scenario=scenario_with_options(tmp_path), dofs=('roll',)))
