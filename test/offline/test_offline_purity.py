"""Evaluation and identification import numpy/numba/matplotlib, never rclpy or messages."""

from __future__ import annotations

import subprocess
import sys

MODULES = ('rov_control.evaluation', 'rov_control.evaluation.plots',
           'rov_control.identification', 'rov_control.cli.evaluate', 'rov_control.cli.identify',
           'rov_control.cli.bag')


def test_offline_modules_do_not_import_ros() -> None:
    code = ('import sys\n'
            f'for name in {MODULES!r}:\n'
            '    __import__(name)\n'
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'rosidl_runtime_py', 'nav_msgs', 'geometry_msgs', 'std_msgs'))\n"
            'print(bad)\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == '[]', out.stdout
