"""The codec is pure numpy/struct: it imports neither rclpy nor message packages, nor the
layers above it (bag, ros)."""

from __future__ import annotations

from pathlib import Path
import subprocess
import sys

CODEC_MODULES = ('rov_control.codec.errors', 'rov_control.codec.layout',
                 'rov_control.codec.batch', 'rov_control.codec.columns',
                 'rov_control.codec.trajectory', 'rov_control.codec.views',
                 'rov_control.codec.msgdefs')


def test_codec_imports_no_ros_and_no_upper_layer() -> None:
    code = ('import sys\n'
            f'for name in {CODEC_MODULES!r}:\n'
            '    __import__(name)\n'
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'rosidl_runtime_py', 'nav_msgs', 'geometry_msgs', 'std_msgs', "
            "'sensor_msgs', 'trajectory_msgs', 'rosgraph_msgs') "
            "or m.startswith(('rov_control.bag', 'rov_control.ros', 'rov_control.analysis', "
            "'rov_control.cli')))\n"
            'print(bad)\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, cwd=Path(__file__).resolve().parents[2])
    assert out.stdout.strip() == '[]', out.stdout
