"""Vectorised CDR codecs against two independent implementations (rosbags, mcap_ros2)."""

from __future__ import annotations

import string
from typing import Any, Callable

import numpy as np
import pytest

from rov_control.codec import columns, trajectory
from rov_control.codec.batch import CdrBatch
from rov_control.codec.errors import CdrFormatError

NAMES = ['surge', 'sway', 'heave', 'yaw']
TOL = dict(rtol=0, atol=0)


def _frame(k: int) -> str:
    return string.ascii_lowercase[:k]


def _random_odometry(rng: np.random.Generator, n: int) -> dict[str, Any]:
    return {
        'stamp_ns': rng.integers(-2 * 10**9, 2**31 * 10**9 - 1, n),
        'position': rng.normal(size=(n, 3)),
        'orientation_xyzw': rng.normal(size=(n, 4)),
        'linear': rng.normal(size=(n, 3)),
        'angular': rng.normal(size=(n, 3)),
    }


def _stamp(msg_stamp: Any) -> int:
    return int(msg_stamp.sec) * 10**9 + int(msg_stamp.nanosec)


def _xyz(v: Any) -> list[float]:
    return [v.x, v.y, v.z]


def _xyzw(q: Any) -> list[float]:
    return [q.x, q.y, q.z, q.w]


@pytest.mark.parametrize('k', range(10))
def test_odometry_rows_decode_identically_elsewhere(
    k: int, store: Any, mcap_decode: Callable[[str, bytes], Any]
) -> None:
    rng = np.random.default_rng(k)
    values = _random_odometry(rng, 6)
    child = _frame((k * 3) % 10)
    rows = columns.encode_odometry(frame_id=_frame(k), child_frame_id=child, **values)
    assert rows.dtype == np.uint8 and rows.shape[0] == 6
    for i, row in enumerate(rows):
        for msg in (store.deserialize_cdr(row.tobytes(), 'nav_msgs/msg/Odometry'),
                    mcap_decode('nav_msgs/msg/Odometry', row.tobytes())):
            assert _stamp(msg.header.stamp) == values['stamp_ns'][i]
            assert msg.header.frame_id == _frame(k)
            assert msg.child_frame_id == child
            np.testing.assert_allclose(_xyz(msg.pose.pose.position), values['position'][i],
                                       **TOL)
            np.testing.assert_allclose(_xyzw(msg.pose.pose.orientation),
                                       values['orientation_xyzw'][i], **TOL)
            np.testing.assert_allclose(_xyz(msg.twist.twist.linear), values['linear'][i], **TOL)
            np.testing.assert_allclose(_xyz(msg.twist.twist.angular), values['angular'][i],
                                       **TOL)
            assert not np.any(msg.pose.covariance) and not np.any(msg.twist.covariance)
    # and the length is exactly what rosbags serializes for the same message
    again = store.serialize_cdr(store.deserialize_cdr(rows[0].tobytes(),
                                                      'nav_msgs/msg/Odometry'),
                                'nav_msgs/msg/Odometry')
    assert bytes(again) == rows[0].tobytes()


@pytest.mark.parametrize('k', range(10))
def test_wrench_rows_decode_identically_elsewhere(
    k: int, store: Any, mcap_decode: Callable[[str, bytes], Any]
) -> None:
    rng = np.random.default_rng(100 + k)
    stamps = rng.integers(0, 10**15, 5)
    force, torque = rng.normal(size=(2, 5, 3))
    rows = columns.encode_wrench(stamps, _frame(k), force, torque)
    for i, row in enumerate(rows):
        raw = row.tobytes()
        assert bytes(store.serialize_cdr(
            store.deserialize_cdr(raw, 'geometry_msgs/msg/WrenchStamped'),
            'geometry_msgs/msg/WrenchStamped')) == raw
        msg = mcap_decode('geometry_msgs/msg/WrenchStamped', raw)
        assert _stamp(msg.header.stamp) == stamps[i] and msg.header.frame_id == _frame(k)
        np.testing.assert_allclose(_xyz(msg.wrench.force), force[i], **TOL)
        np.testing.assert_allclose(_xyz(msg.wrench.torque), torque[i], **TOL)


@pytest.mark.parametrize('names', [NAMES, ['x'], ['', 'ab', 'abcdefghi', 'abc'], []])
@pytest.mark.parametrize('k', [0, 1, 3, 4, 5, 8])
def test_joint_state_rows_decode_identically_elsewhere(
    names: list[str], k: int, store: Any, mcap_decode: Callable[[str, bytes], Any]
) -> None:
    rng = np.random.default_rng(k)
    d = len(names)
    stamps = rng.integers(0, 10**15, 4)
    pos, vel, eff = rng.normal(size=(3, 4, d))
    rows = columns.encode_joint_state(stamps, _frame(k), names, pos, vel, eff)
    for i, row in enumerate(rows):
        raw = row.tobytes()
        ros = store.deserialize_cdr(raw, 'sensor_msgs/msg/JointState')
        assert bytes(store.serialize_cdr(ros, 'sensor_msgs/msg/JointState')) == raw
        for msg in (ros, mcap_decode('sensor_msgs/msg/JointState', raw)):
            assert _stamp(msg.header.stamp) == stamps[i] and msg.header.frame_id == _frame(k)
            assert list(msg.name) == names
            np.testing.assert_allclose(np.asarray(msg.position, float), pos[i], **TOL)
            np.testing.assert_allclose(np.asarray(msg.velocity, float), vel[i], **TOL)
            np.testing.assert_allclose(np.asarray(msg.effort, float), eff[i], **TOL)
    decoded = columns.decode_joint_state(rows)
    assert decoded.name.shape == (4, d) and (d == 0 or (decoded.name == names).all())
    np.testing.assert_array_equal(decoded.position, pos)


@pytest.mark.parametrize('shape,labels', [((4, 4), ('dof', 'param')), ((1, 3), ('', 'ab')),
                                          ((3, 0), ('dof', 'param'))])
def test_multiarray_rows_decode_identically_elsewhere(
    shape: tuple[int, int], labels: tuple[str, str], store: Any,
    mcap_decode: Callable[[str, bytes], Any],
) -> None:
    data = np.random.default_rng(7).normal(size=(5, *shape))
    rows = columns.encode_float64_multiarray(data, labels)
    r, c = shape
    for i, row in enumerate(rows):
        raw = row.tobytes()
        ros = store.deserialize_cdr(raw, 'std_msgs/msg/Float64MultiArray')
        assert bytes(store.serialize_cdr(ros, 'std_msgs/msg/Float64MultiArray')) == raw
        for msg in (ros, mcap_decode('std_msgs/msg/Float64MultiArray', raw)):
            dims = [(x.label, x.size, x.stride) for x in msg.layout.dim]
            assert dims == [(labels[0], r, r * c), (labels[1], c, c)]
            assert msg.layout.data_offset == 0
            np.testing.assert_allclose(np.asarray(msg.data, float), data[i].reshape(-1), **TOL)
    decoded = columns.decode_float64_multiarray(rows)
    assert decoded.labels == labels and decoded.sizes == shape
    np.testing.assert_array_equal(decoded.data, data)


def test_clock_rows_decode_identically_elsewhere(
    store: Any, mcap_decode: Callable[[str, bytes], Any]
) -> None:
    stamps = np.array([0, 1, 10**9 - 1, 10**9, -1, -(10**9) - 5, (2**31 - 1) * 10**9])
    rows = columns.encode_clock(stamps)
    for i, row in enumerate(rows):
        for msg in (store.deserialize_cdr(row.tobytes(), 'rosgraph_msgs/msg/Clock'),
                    mcap_decode('rosgraph_msgs/msg/Clock', row.tobytes())):
            assert _stamp(msg.clock) == stamps[i]
            assert 0 <= msg.clock.nanosec < 10**9
    np.testing.assert_array_equal(columns.decode_clock(rows).stamp_ns, stamps)


def test_trajectory_encoding_decodes_identically_elsewhere(
    store: Any, mcap_decode: Callable[[str, bytes], Any]
) -> None:
    rng = np.random.default_rng(3)
    p = 5
    cols = rng.normal(size=(5, p, 3))
    rot = rng.normal(size=(p, 4))
    tfs = np.arange(p) * 250_000_000
    raw = trajectory.encode_multidof_trajectory(12345, 'odom_ned', ['base_link_fsd'], cols[0], rot,
                                                cols[1], cols[2], cols[3], cols[4], tfs)
    typ = 'trajectory_msgs/msg/MultiDOFJointTrajectory'
    ros = store.deserialize_cdr(raw, typ)
    assert bytes(store.serialize_cdr(ros, typ)) == raw
    for msg in (ros, mcap_decode(typ, raw)):
        assert _stamp(msg.header.stamp) == 12345 and msg.header.frame_id == 'odom_ned'
        assert list(msg.joint_names) == ['base_link_fsd']
        assert len(msg.points) == p
        for i, point in enumerate(msg.points):
            assert len(point.transforms) == len(point.velocities) == 1
            np.testing.assert_allclose(_xyz(point.transforms[0].translation), cols[0][i], **TOL)
            np.testing.assert_allclose(_xyzw(point.transforms[0].rotation), rot[i], **TOL)
            np.testing.assert_allclose(_xyz(point.velocities[0].linear), cols[1][i], **TOL)
            np.testing.assert_allclose(_xyz(point.velocities[0].angular), cols[2][i], **TOL)
            np.testing.assert_allclose(_xyz(point.accelerations[0].linear), cols[3][i], **TOL)
            np.testing.assert_allclose(_xyz(point.accelerations[0].angular), cols[4][i], **TOL)
            assert _stamp(point.time_from_start) == tfs[i]
    back = trajectory.decode_multidof_trajectory(raw)
    assert back.stamp_ns == 12345 and back.joint_names == ('base_link_fsd',)
    np.testing.assert_array_equal(back.translation, cols[0])
    np.testing.assert_array_equal(back.rotation_xyzw, rot)
    np.testing.assert_array_equal(back.angular_acceleration, cols[4])
    np.testing.assert_array_equal(back.time_from_start_ns, tfs)


# ---- decoders against rosbags' serializer -----------------------------------------------------


def _header(store: Any, stamp: int, frame: str) -> Any:
    t = store.types['builtin_interfaces/msg/Time'](sec=stamp // 10**9, nanosec=stamp % 10**9)
    return store.types['std_msgs/msg/Header'](stamp=t, frame_id=frame)


def _vec(store: Any, v: np.ndarray) -> Any:
    return store.types['geometry_msgs/msg/Vector3'](x=v[0], y=v[1], z=v[2])


def test_odometry_decoder_reads_rosbags_serialization(store: Any) -> None:
    rng = np.random.default_rng(11)
    n = 60
    values = _random_odometry(rng, n)
    frames = [_frame(int(x)) for x in rng.integers(0, 10, n)]
    children = [_frame(int(x)) for x in rng.integers(0, 10, n)]
    cov = rng.normal(size=(n, 2, 36))
    ty = store.types
    payloads = []
    for i in range(n):
        pose = ty['geometry_msgs/msg/Pose'](
            position=ty['geometry_msgs/msg/Point'](*values['position'][i]),
            orientation=ty['geometry_msgs/msg/Quaternion'](*values['orientation_xyzw'][i]))
        twist = ty['geometry_msgs/msg/Twist'](linear=_vec(store, values['linear'][i]),
                                              angular=_vec(store, values['angular'][i]))
        msg = ty['nav_msgs/msg/Odometry'](
            header=_header(store, int(values['stamp_ns'][i]), frames[i]),
            child_frame_id=children[i],
            pose=ty['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=cov[i, 0]),
            twist=ty['geometry_msgs/msg/TwistWithCovariance'](
                twist=twist, covariance=cov[i, 1]))
        payloads.append(bytes(store.serialize_cdr(msg, 'nav_msgs/msg/Odometry')))
    out = columns.decode_odometry(payloads)
    np.testing.assert_array_equal(out.stamp_ns, values['stamp_ns'])
    assert out.frame_id.tolist() == frames and out.child_frame_id.tolist() == children
    for key in ('position', 'orientation_xyzw', 'linear', 'angular'):
        np.testing.assert_array_equal(getattr(out, key), values[key])
    np.testing.assert_array_equal(out.pose_covariance, cov[:, 0].reshape(n, 6, 6))
    np.testing.assert_array_equal(out.twist_covariance, cov[:, 1].reshape(n, 6, 6))


def test_wrench_decoder_reads_rosbags_serialization(store: Any) -> None:
    rng = np.random.default_rng(12)
    n = 40
    stamps = rng.integers(0, 10**16, n)
    force, torque = rng.normal(size=(2, n, 3))
    frames = [_frame(int(x)) for x in rng.integers(0, 10, n)]
    ty = store.types
    payloads = [bytes(store.serialize_cdr(ty['geometry_msgs/msg/WrenchStamped'](
        header=_header(store, int(stamps[i]), frames[i]),
        wrench=ty['geometry_msgs/msg/Wrench'](force=_vec(store, force[i]),
                                              torque=_vec(store, torque[i]))),
        'geometry_msgs/msg/WrenchStamped')) for i in range(n)]
    out = columns.decode_wrench(payloads)
    np.testing.assert_array_equal(out.stamp_ns, stamps)
    assert out.frame_id.tolist() == frames
    np.testing.assert_array_equal(out.force, force)
    np.testing.assert_array_equal(out.torque, torque)


def test_joint_state_decoder_reads_rosbags_serialization(store: Any) -> None:
    rng = np.random.default_rng(13)
    n, d = 50, 4
    stamps = rng.integers(0, 10**16, n)
    values = rng.normal(size=(3, n, d))
    empty = rng.random((3, n)) < 0.2
    names = [[_frame(int(x)) + str(j) for j, x in enumerate(rng.integers(0, 9, d))]
             for _ in range(n)]
    frames = [_frame(int(x)) for x in rng.integers(0, 10, n)]
    ty = store.types
    payloads = []
    for i in range(n):
        seqs = [np.zeros(0) if empty[k, i] else values[k, i] for k in range(3)]
        payloads.append(bytes(store.serialize_cdr(ty['sensor_msgs/msg/JointState'](
            header=_header(store, int(stamps[i]), frames[i]), name=names[i],
            position=seqs[0], velocity=seqs[1], effort=seqs[2]),
            'sensor_msgs/msg/JointState')))
    out = columns.decode_joint_state(payloads)
    np.testing.assert_array_equal(out.stamp_ns, stamps)
    assert out.frame_id.tolist() == frames
    assert out.name.tolist() == names
    for k, key in enumerate(('position', 'velocity', 'effort')):
        expected = np.where(empty[k][:, None], np.nan, values[k])
        np.testing.assert_array_equal(getattr(out, key), expected)


def test_multiarray_decoder_reads_rosbags_serialization(store: Any) -> None:
    rng = np.random.default_rng(14)
    n = 30
    data = rng.normal(size=(n, 4, 4))
    ty = store.types
    dim = ty['std_msgs/msg/MultiArrayDimension']

    def message(values: np.ndarray, labels: tuple[str, str]) -> bytes:
        layout = ty['std_msgs/msg/MultiArrayLayout'](
            dim=[dim(label=labels[0], size=4, stride=16), dim(label=labels[1], size=4, stride=4)],
            data_offset=0)
        return bytes(store.serialize_cdr(ty['std_msgs/msg/Float64MultiArray'](
            layout=layout, data=values.reshape(-1)), 'std_msgs/msg/Float64MultiArray'))

    out = columns.decode_float64_multiarray([message(x, ('dof', 'param')) for x in data])
    assert out.labels == ('dof', 'param') and out.sizes == (4, 4)
    np.testing.assert_array_equal(out.data, data)
    mixed = columns.decode_float64_multiarray(
        [message(x, ('dof', 'param') if i % 2 else ('a', 'b')) for i, x in enumerate(data)])
    assert mixed.labels == () and mixed.sizes == ()
    np.testing.assert_array_equal(mixed.data, data.reshape(n, 16))


def test_clock_decoder_reads_rosbags_serialization(store: Any) -> None:
    stamps = np.random.default_rng(15).integers(0, 2**31 * 10**9, 25)
    ty = store.types
    payloads = [bytes(store.serialize_cdr(ty['rosgraph_msgs/msg/Clock'](
        clock=ty['builtin_interfaces/msg/Time'](sec=int(s) // 10**9, nanosec=int(s) % 10**9)),
        'rosgraph_msgs/msg/Clock')) for s in stamps]
    np.testing.assert_array_equal(columns.decode_clock(payloads).stamp_ns, stamps)


# header strings of lengths that put the first point on and off the CDR 8-byte grid
FRAME_IDS = ('odom_ned', '', 'o', 'odom')


def _rosbags_trajectory(store: Any, v: np.ndarray, frame_id: str,
                        extra: dict[int, str] | None = None) -> bytes:
    """A MultiDOFJointTrajectory of the rows of ``v`` serialized by rosbags; ``extra``: point
    -> 'more' (a second transform, velocity and acceleration) or 'none' (no velocity)."""
    ty = store.types
    points = []
    for i in range(v.shape[0]):
        tf = ty['geometry_msgs/msg/Transform'](
            translation=_vec(store, v[i, 0:3]),
            rotation=ty['geometry_msgs/msg/Quaternion'](*v[i, 3:7]))
        tw = [ty['geometry_msgs/msg/Twist'](linear=_vec(store, v[i, a:a + 3]),
                                            angular=_vec(store, v[i, a + 3:a + 6]))
              for a in (7, 13)]
        kind = (extra or {}).get(i)
        more = 2 if kind == 'more' else 1
        points.append(ty['trajectory_msgs/msg/MultiDOFJointTrajectoryPoint'](
            transforms=[tf] * more, velocities=[] if kind == 'none' else [tw[0]] * more,
            accelerations=[tw[1]] * more,
            time_from_start=ty['builtin_interfaces/msg/Duration'](sec=i, nanosec=7)))
    msg = ty['trajectory_msgs/msg/MultiDOFJointTrajectory'](
        header=_header(store, 5, frame_id), joint_names=['base_link_fsd'], points=points)
    return bytes(store.serialize_cdr(msg, 'trajectory_msgs/msg/MultiDOFJointTrajectory'))


def _columns(out: trajectory.TrajectoryPoints) -> np.ndarray:
    return np.hstack([out.translation, out.rotation_xyzw, out.linear_velocity,
                      out.angular_velocity, out.linear_acceleration, out.angular_acceleration])


@pytest.mark.parametrize('frame_id', FRAME_IDS)
def test_trajectory_decoder_reads_rosbags_serialization(store: Any, frame_id: str) -> None:
    rng = np.random.default_rng(16)
    p = 4
    v = rng.normal(size=(p, 19))
    out = trajectory.decode_multidof_trajectory(_rosbags_trajectory(store, v, frame_id))
    assert out.stamp_ns == 5 and out.frame_id == frame_id
    np.testing.assert_array_equal(_columns(out), v)
    np.testing.assert_array_equal(out.time_from_start_ns, np.arange(p) * 10**9 + 7)
    np.testing.assert_array_equal(out.counts, np.ones((p, 3)))


@pytest.mark.parametrize('frame_id', FRAME_IDS)
@pytest.mark.parametrize('extra', [{0: 'more'}, {2: 'more'}, {1: 'none'}, {3: 'none'}])
def test_trajectory_points_with_other_counts_are_read_too(store: Any, frame_id: str,
                                                          extra: dict[int, str]) -> None:
    """The record-array fast path reads only points of one transform, velocity and
    acceleration; a trajectory with any other point is read point by point, first of each."""
    v = np.random.default_rng(17).normal(size=(5, 19))
    out = trajectory.decode_multidof_trajectory(_rosbags_trajectory(store, v, frame_id, extra))
    want = v.copy()
    counts = np.ones((5, 3))
    for i, kind in extra.items():
        if kind == 'none':
            want[i, 7:13] = np.nan
            counts[i, 1] = 0
        else:
            counts[i] = 2
    np.testing.assert_array_equal(_columns(out), want)
    np.testing.assert_array_equal(out.counts, counts)
    np.testing.assert_array_equal(out.time_from_start_ns, np.arange(5) * 10**9 + 7)


@pytest.mark.parametrize('frame_id', FRAME_IDS)
def test_trajectory_encoding_is_rosbags_serialization(store: Any, frame_id: str) -> None:
    """On and off the 8-byte grid, the encoder writes rosbags' bytes to the byte."""
    v = np.random.default_rng(18).normal(size=(6, 19))
    tfs = np.arange(6) * 10**9 + 7
    raw = trajectory.encode_multidof_trajectory(5, frame_id, ['base_link_fsd'], v[:, 0:3],
                                                v[:, 3:7], v[:, 7:10], v[:, 10:13],
                                                v[:, 13:16], v[:, 16:19], tfs)
    assert raw == _rosbags_trajectory(store, v, frame_id)


# ---- grouping, order, padding, corruption -----------------------------------------------------


def test_mixed_layouts_are_grouped_and_order_is_restored() -> None:
    rng = np.random.default_rng(21)
    n = 20
    values = _random_odometry(rng, n)
    a = columns.encode_odometry(frame_id='odom', child_frame_id='base', **values)
    b = columns.encode_odometry(frame_id='odom_ned_longer', child_frame_id='b', **values)
    c = columns.encode_odometry(frame_id='odox', child_frame_id='base',
                                **values)  # same length as a
    pick = rng.integers(0, 3, n)
    rows = [(a, b, c)[k][i].tobytes() for i, k in enumerate(pick)]
    out = columns.decode_odometry(rows)
    assert out.frame_id.tolist() == [('odom', 'odom_ned_longer', 'odox')[k] for k in pick]
    np.testing.assert_array_equal(out.stamp_ns, values['stamp_ns'])
    np.testing.assert_array_equal(out.position, values['position'])


def test_trailing_padding_is_ignored() -> None:
    rows = columns.encode_joint_state([1, 2], 'f', NAMES, np.ones((2, 4)), np.ones((2, 4)),
                                      np.ones((2, 4)))
    padded = [rows[0].tobytes() + b'\x00' * 4, rows[1].tobytes() + b'\xaa' * 12]
    out = columns.decode_joint_state(padded)
    np.testing.assert_array_equal(out.stamp_ns, [1, 2])
    assert out.name.tolist() == [NAMES, NAMES]


def test_flat_buffer_and_2d_array_inputs_agree() -> None:
    rows = columns.encode_clock(np.arange(5) * 7)
    batch = CdrBatch(rows.reshape(-1), np.arange(5) * rows.shape[1],
                     np.full(5, rows.shape[1]))
    for payload in (rows, batch, [r.tobytes() for r in rows]):
        np.testing.assert_array_equal(columns.decode_clock(payload).stamp_ns, np.arange(5) * 7)


@pytest.mark.parametrize('decode,rows', [
    (columns.decode_odometry, columns.encode_odometry([1], 'abc', 'd', [[0] * 3], [[0] * 4],
                                                      [[0] * 3], [[0] * 3])),
    (columns.decode_joint_state, columns.encode_joint_state([1], 'abc', NAMES, [[1] * 4],
                                                            [[2] * 4], [[3] * 4])),
    (columns.decode_float64_multiarray, columns.encode_float64_multiarray(np.ones((1, 2, 3)))),
    (columns.decode_wrench, columns.encode_wrench([1], 'abc', [[0] * 3], [[0] * 3])),
    (columns.decode_clock, columns.encode_clock([1])),
])
def test_truncated_payloads_raise_format_error(decode: Callable[[Any], Any],
                                               rows: np.ndarray) -> None:
    raw = rows[0].tobytes()
    for cut in range(len(raw)):
        with pytest.raises(CdrFormatError):
            decode([raw[:cut]])


def test_corrupt_payloads_raise_format_error() -> None:
    raw = bytearray(columns.encode_joint_state([1], 'abc', NAMES, [[1] * 4], [[2] * 4],
                                               [[3] * 4])[0].tobytes())
    big_endian = bytes(b'\x00\x00' + raw[2:])
    with pytest.raises(CdrFormatError, match='encapsulation'):
        columns.decode_joint_state([big_endian])
    huge = bytearray(raw)
    huge[20:24] = (2**31).to_bytes(4, 'little')  # name count
    with pytest.raises(CdrFormatError):
        columns.decode_joint_state([bytes(huge)])
    rng = np.random.default_rng(5)
    for _ in range(300):  # random damage: a CdrFormatError or a decode, never another error
        bad = bytearray(raw)
        bad[int(rng.integers(4, len(bad)))] = int(rng.integers(0, 256))
        try:
            columns.decode_joint_state([bytes(bad)])
        except CdrFormatError:
            pass
    with pytest.raises(CdrFormatError):
        trajectory.decode_multidof_trajectory(b'\x00\x01\x00\x00\x05')


def test_encoders_validate_their_inputs() -> None:
    with pytest.raises(ValueError, match='position'):
        columns.encode_odometry([1, 2], 'a', 'b', np.zeros((3, 3)), np.zeros((2, 4)),
                                np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match='NUL'):
        columns.encode_wrench([1], 'a\x00b', np.zeros((1, 3)), np.zeros((1, 3)))
    with pytest.raises(ValueError, match='int32'):
        columns.encode_clock([2**31 * 10**9])
    with pytest.raises(ValueError, match='shape'):
        columns.encode_float64_multiarray(np.zeros((2, 3)))


def test_rclpy_serialization_agrees_when_available() -> None:
    """Ground truth from the ROS middleware's own typesupport, where the wheels are present."""
    serialization = pytest.importorskip('rclpy.serialization')
    nav = pytest.importorskip('nav_msgs.msg')
    sensor = pytest.importorskip('sensor_msgs.msg')
    rows = columns.encode_odometry([3 * 10**9 + 4], 'odom_ned', 'base_link_fsd', [[1, 2, 3]],
                                   [[0, 0, 0.6, 0.8]], [[4, 5, 6]], [[7, 8, 9]])
    msg = serialization.deserialize_message(rows[0].tobytes(), nav.Odometry)
    assert msg.header.frame_id == 'odom_ned' and msg.header.stamp.sec == 3
    assert msg.pose.pose.position.z == 3 and msg.twist.twist.angular.z == 9
    again = serialization.serialize_message(msg)  # its padding bytes are not zeroed
    assert len(again) == rows.shape[1]
    back = columns.decode_odometry([again])
    assert back.frame_id.tolist() == ['odom_ned'] and back.stamp_ns.tolist() == [3 * 10**9 + 4]
    np.testing.assert_array_equal(back.orientation_xyzw, [[0, 0, 0.6, 0.8]])
    js = sensor.JointState()
    js.header.frame_id = 'abcd'
    js.name = NAMES
    js.position = [1.0, 2.0, 3.0, 4.0]
    js.velocity = []
    js.effort = [5.0, 6.0, 7.0, 8.0]
    out = columns.decode_joint_state([serialization.serialize_message(js)])
    assert out.name.tolist() == [NAMES] and out.frame_id.tolist() == ['abcd']
    np.testing.assert_array_equal(out.position, [[1, 2, 3, 4]])
    assert np.isnan(out.velocity).all()
    np.testing.assert_array_equal(out.effort, [[5, 6, 7, 8]])
