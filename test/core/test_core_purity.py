"""The numerical core and the offline tools import numpy (numba, matplotlib, mcap), never rclpy
or message packages: they run where ROS is not installed."""

from __future__ import annotations

import subprocess
import sys

CORE_MODULES = ('rov_sim.params', 'rov_sim.dynamics', 'rov_sim.validation', 'rov_sim.jit',
                'rov_sim.thrusters', 'rov_sim.plant_options', 'rov_control.core.laws',
                'rov_control.core.reference', 'rov_control.core.sampled_data',
                'rov_control.sim.kernel',
                'rov_control.sim.simulator', 'rov_control.sim.scenario', 'rov_control.core.config',
                'rov_control.sim.options', 'rov_sim.sensing', 'rov_sim.disturbance',
                'rov_control.core.safeguards', 'rov_control.core.frames',
                'rov_control.core.loop', 'rov_control.core.defaults',
                'rov_control.analysis.claims',
                'rov_control.analysis.robustness', 'rov_control.bag', 'rov_control.bag.export',
                'rov_control.analysis.evaluation', 'rov_control.analysis.evaluation.plots',
                'rov_control.analysis.identification', 'rov_control.ros.controller_options',
                'rov_control.cli.simulate', 'rov_control.cli.evaluate',
                'rov_control.cli.identify', 'rov_control.cli.bag', 'rov_control.cli.robustness')


def test_core_does_not_import_ros() -> None:
    code = ('import sys\n'
            f'for name in {CORE_MODULES!r}:\n'
            '    __import__(name)\n'
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'rosidl_runtime_py', 'nav_msgs', 'geometry_msgs', 'std_msgs'))\n"
            'print(bad)\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == '[]', out.stdout
