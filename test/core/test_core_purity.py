"""The numerical core imports numpy (and optionally numba), never rclpy or message packages."""

from __future__ import annotations

import subprocess
import sys

CORE_MODULES = ('rov_sim.params', 'rov_sim.dynamics', 'rov_sim.validation', 'rov_sim.jit',
                'rov_control.laws', 'rov_control.reference', 'rov_control.sampled_data',
                'rov_control.simulator', 'rov_control.scenario', 'rov_control.control_config')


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
