"""The bag subpackage's independence from rclpy."""

from __future__ import annotations

from pathlib import Path
import subprocess
import sys


def test_bag_subpackage_does_not_import_rclpy() -> None:
    code = ('import sys, rov_control.bag\n'
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'rosidl_runtime_py', 'nav_msgs', 'geometry_msgs', 'std_msgs'))\n"
            'print(bad)\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, cwd=Path(__file__).resolve().parents[2])
    assert out.stdout.strip() == '[]', out.stdout
