"""Identification of the decoupled plant (3) from recorded thrust and velocity (Section 2).

- :mod:`.identifier`: the stable adaptive identifier and batch least squares (pure numpy/numba),
  and the paper's model error e_i = mean |v_model - v_p|.
- :mod:`.experiment`: the open-loop sinusoidal-thrust experiment (identification scenario YAML),
  its simulation and bag, and reading thrust and velocity back from any bag.
"""

from __future__ import annotations

from rov_control.analysis.identification.experiment import (
    Experiment,
    IdentificationData,
    load_experiment,
    read_identification_bag,
    run_experiment,
    write_experiment_bag,
)
from rov_control.analysis.identification.identifier import (
    adaptive_identify,
    IdentificationError,
    IdentificationResult,
    least_squares_identify,
    model_error,
    simulate_velocity,
)
from rov_sim.params import lumped_to_physical, physical_to_lumped

__all__ = ['Experiment', 'IdentificationData', 'IdentificationError',
           'IdentificationResult', 'adaptive_identify',
           'least_squares_identify', 'load_experiment', 'lumped_to_physical', 'model_error',
           'physical_to_lumped', 'read_identification_bag', 'run_experiment',
           'simulate_velocity', 'write_experiment_bag']
