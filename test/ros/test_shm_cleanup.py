"""Cleaning Fast DDS shared memory must never break a participant that is still alive.

``rov study`` runs several graphs at once; each removes the /dev/shm files it leaves when it
ends. Those files were judged one by one ("is this file open or mapped by a live process?"),
but a live participant keeps only the ``_el`` lock files open: its segment and port files were
removed under it, and every message later sent to it over shared memory was lost (the study's
monitor then saw no recorder status at all). These tests pin the family rule.
"""

from __future__ import annotations

import harness
from std_msgs.msg import String

from rov_control.ros import bringup


def _segments(names: set[str]) -> set[str]:
    return {n for n in names if not n.startswith('sem.') and not n.endswith('_el')}


def test_a_live_participants_segments_are_not_in_use_file_by_file(ros_session):
    """The reason for the family rule: the per-file scan misses a live participant's segments
    (this is the check the old cleanup relied on, shown to fail)."""
    before = bringup.shm_files()
    with harness.Probe('shm_live'):
        new = bringup.shm_files() - before
        assert _segments(new), f'no new Fast DDS segment for a participant: {sorted(new)}'
        assert _segments(new) - bringup.shm_files_in_use(), 'segments now seen in use'
        assert {bringup.shm_family(n) for n in new} <= {
            bringup.shm_family(n) for n in bringup.shm_files_in_use()}


def test_cleanup_keeps_a_live_participant_reachable(ros_session, tmp_path):
    before = bringup.shm_files()
    with harness.Probe('shm_listener') as listener:
        received = listener.collect(String, '/shm_cleanup/chatter', 10)
        new = bringup.shm_files() - before
        removed = bringup.cleanup_shm(before)
        assert not set(removed) & new, f'removed files of a live participant: {removed}'
        assert new <= bringup.shm_files()
        with ros_session.graph('shm-talker') as graph:
            graph.start('talker', [
                harness.sys.executable, '-c',
                'import rclpy, time\n'
                'from std_msgs.msg import String\n'
                'rclpy.init()\n'
                'node = rclpy.create_node("shm_talker")\n'
                'pub = node.create_publisher(String, "/shm_cleanup/chatter", 10)\n'
                'for _ in range(400):\n'
                '    pub.publish(String(data="hello"))\n'
                '    time.sleep(0.05)\n'])
            listener.wait_for_messages(received, 3, 20.0, 'messages over shared memory')
    assert received[0].data == 'hello'


def test_cleanup_removes_what_a_killed_participant_left(ros_session):
    before = bringup.shm_files()
    with ros_session.graph('shm-killed') as graph:
        child = graph.start('sleeper', [
            harness.sys.executable, '-c',
            'import rclpy, time\n'
            'rclpy.init()\n'
            'node = rclpy.create_node("shm_sleeper")\n'
            'time.sleep(60)\n'])
        deadline = harness.time.monotonic() + 20.0
        while not _segments(bringup.shm_files() - before):
            assert harness.time.monotonic() < deadline, 'the participant made no segment'
            assert harness.wait_exit_or_none(child, 0.05) is None, child.output()
        left = bringup.shm_files() - before
        child.process.kill()
        harness.wait_exit(child, 10.0)
    assert not (left & bringup.shm_files()), sorted(left & bringup.shm_files())
