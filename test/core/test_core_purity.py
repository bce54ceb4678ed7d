"""The numerical core and the offline tools import numpy (numba, matplotlib, mcap), never rclpy
or message packages: they run where ROS is not installed."""

from __future__ import annotations

import subprocess
import sys

CORE_MODULES = ('rov_sim.params', 'rov_sim.dynamics', 'rov_sim.validation', 'rov_sim.jit',
                'rov_sim.thrusters', 'rov_sim.plant_options', 'rov_control.laws',
                'rov_control.reference', 'rov_control.sampled_data', 'rov_control.batch_kernel',
                'rov_control.simulator', 'rov_control.scenario', 'rov_control.control_config',
                'rov_control.options', 'rov_control.sensing', 'rov_control.disturbance',
                'rov_control.safeguards', 'rov_control.frames', 'rov_control.claims',
                'rov_control.robustness', 'rov_control.bag', 'rov_control.bag_export',
                'rov_control.evaluation', 'rov_control.evaluation.plots',
                'rov_control.identification', 'rov_control.nodes.controller_options',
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
