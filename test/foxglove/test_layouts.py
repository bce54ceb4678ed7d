"""The Foxglove/Lichtblick layouts in config/foxglove/: the layout format (``configById`` +
a mosaic ``layout`` tree, Tab panels with their own trees) and every message path they plot,
resolved against the ros2msg definitions of the topics the project publishes."""

from __future__ import annotations

import json
from pathlib import Path
import re
from typing import Any, Iterator

import foxglove.layouts as fl
import foxglove_format
import pytest
from rosbags.typesys import get_typestore, Stores

from rov_control.bag.export import VEHICLE_TOPICS
from rov_control.cli.view import TOPIC_TYPES

ROOT = Path(__file__).resolve().parents[2]
LAYOUTS = ROOT / 'config' / 'foxglove'
STORE = get_typestore(Stores.ROS2_JAZZY)
TYPES = {'/' + entry.split('=')[0].lstrip('/'): entry.split('=')[1] for entry in TOPIC_TYPES}
TYPES.update({'/' + name: msgtype for name, msgtype in VEHICLE_TOPICS.items()})  # 6-DOF vehicle
LAWS = ('pd', 'el', 'nl', 'ael', 'anl', 'eanl')
# the keys the Foxglove app's panel configurations have (foxglove-sdk's layout model)
PLOT_KEYS = set(fl.PlotConfig()._to_dict()) | set(foxglove_format.TITLE_KEYS)
SERIES_KEYS = set(fl.PlotSeries(value='')._to_dict())
THREE_D_KEYS = set(fl.ThreeDeeConfig()._to_dict()) | set(foxglove_format.TITLE_KEYS)
POSE_KEYS = set(fl.BaseRendererPoseTopicSettings()._to_dict())
PATH_RE = re.compile(r'^(/[A-Za-z0-9_/]+?)((?:\.[A-Za-z_][A-Za-z0-9_]*(?:\[(?:\d+|:)\])?)+)$')


def leaves(tree: Any) -> Iterator[str]:
    if isinstance(tree, str):
        yield tree
        return
    assert set(tree) >= {'first', 'second', 'direction'}, tree
    assert tree['direction'] in ('row', 'column')
    assert 0 < tree.get('splitPercentage', 50) < 100
    yield from leaves(tree['first'])
    yield from leaves(tree['second'])


def panel_ids(layout: dict[str, Any]) -> list[str]:
    """Every panel in the layout tree and in the trees of its Tab panels."""
    found, todo = [], list(leaves(layout['layout']))
    while todo:
        panel = todo.pop()
        found.append(panel)
        if panel.startswith('Tab!'):
            config = layout['configById'][panel]
            assert 0 <= config['activeTabIdx'] < len(config['tabs'])
            for tab in config['tabs']:
                assert tab['title']
                todo.extend(leaves(tab['layout']))
    return found


def topic_type(topic: str) -> str:
    """The type of a topic of a run (``/odom``) or of a replayed law (``/anl/odom``)."""
    parts = topic.strip('/').split('/', 1)
    if parts[0] in LAWS and len(parts) == 2:
        topic = '/' + parts[1]
    assert topic in TYPES, topic
    return TYPES[topic]


def resolve(msgtype: str, fields: str) -> str:
    """Walk ``.a.b[0].c`` through the definitions; the type of the final field."""
    current: Any = ('name', msgtype)
    for name, index in re.findall(r'\.([A-Za-z_][A-Za-z0-9_]*)(\[(?:\d+|:)\])?', fields):
        assert current[0] == 'name', (msgtype, fields)
        _, defs = STORE.fielddefs[current[1]]
        spec = dict(defs).get(name)
        assert spec is not None, f'{current[1]} has no field {name} ({msgtype}{fields})'
        kind, detail = int(spec[0]), spec[1]
        if kind in (3, 4):                     # array, sequence
            assert index, f'{name} is an array: index it ({msgtype}{fields})'
            kind, detail = int(detail[0][0]), detail[0][1]
        else:
            assert not index, f'{name} is not an array ({msgtype}{fields})'
        current = ('name', detail) if kind == 2 else ('base', detail)
    assert current[0] == 'base', f'{msgtype}{fields} is a message, not a value to plot'
    return str(current[1][0] if isinstance(current[1], tuple) else current[1])


def test_the_checks_catch_a_wrong_field_and_an_unindexed_array() -> None:
    with pytest.raises(AssertionError, match='no field positionx'):
        resolve('sensor_msgs/msg/JointState', '.positionx[0]')
    with pytest.raises(AssertionError, match='is an array'):
        resolve('sensor_msgs/msg/JointState', '.position')
    assert resolve('nav_msgs/msg/Odometry', '.pose.pose.position.x') == 'float64'


@pytest.mark.parametrize('name', ['run.json', 'compare_laws.json', 'bluerov2.json'])
def test_layout_is_well_formed_and_every_path_resolves(name: str) -> None:
    layout = json.loads((LAYOUTS / name).read_text(encoding='utf-8'))
    assert set(layout) >= {'configById', 'layout', 'globalVariables', 'userNodes',
                           'playbackConfig'}
    ids = panel_ids(layout)
    assert sorted(ids) == sorted(layout['configById']), 'a panel without config or unused'
    plotted = 0
    for panel, config in layout['configById'].items():
        kind = panel.split('!')[0]
        assert kind in ('Plot', 'Tab', '3D'), panel
        if kind == 'Plot':
            assert set(config) <= PLOT_KEYS, set(config) - PLOT_KEYS
            assert all(set(p) <= SERIES_KEYS for p in config['paths'])
            assert config['xAxisVal'] in ('timestamp', 'index', 'custom', 'currentCustom')
            paths = [p['value'] for p in config['paths']]
            if config['xAxisVal'] == 'custom':
                paths.append(config['xAxisPath']['value'])
            for p in config['paths']:
                assert p['timestampMethod'] in ('receiveTime', 'headerStamp'), p
                if p['timestampMethod'] == 'headerStamp':
                    msgtype = topic_type(PATH_RE.match(p['value']).group(1))  # type: ignore
                    assert 'header' in dict(STORE.fielddefs[msgtype][1]), p
            for value in paths:
                match = PATH_RE.match(value)
                assert match, value
                base = resolve(topic_type(match.group(1)), match.group(2))
                assert base.startswith(('float', 'int', 'uint')), (value, base)
                plotted += 1
        if kind == '3D':
            assert set(config) <= THREE_D_KEYS, set(config) - THREE_D_KEYS
            for topic, settings in config['topics'].items():
                msgtype = topic_type(topic)
                assert msgtype in ('nav_msgs/msg/Path', 'nav_msgs/msg/Odometry'), topic
                if msgtype == 'nav_msgs/msg/Odometry':      # drawn as a pose
                    assert set(settings) <= POSE_KEYS, set(settings) - POSE_KEYS
            # no /tf is published: a followed frame would be 'not found' (Lichtblick's
            # error badge); the paths are drawn in their own frame, odom_ned
            assert 'followTf' not in config
    assert plotted >= 12


def test_the_run_layout_plots_every_dof_and_estimate() -> None:
    layout = json.loads((LAYOUTS / 'run.json').read_text(encoding='utf-8'))
    values = {p['value'] for c in layout['configById'].values() for p in c.get('paths', [])}
    for i in range(4):
        for field in ('position', 'velocity', 'effort'):
            assert f'/controller/error.{field}[{i}]' in values
    assert {f'/controller/estimates.data[{k}]' for k in range(16)} <= values
    assert '/path' in layout['configById']['3D!paths']['topics']
    assert '/reference/path' in layout['configById']['3D!paths']['topics']


def test_the_bluerov2_layout_shows_the_attitude_and_the_eight_thrusts() -> None:
    """config/foxglove/bluerov2.json: /odom in 3-D as axes (a pose arrow would hide roll), roll
    and pitch beside it, and every thruster's produced and allocated thrust."""
    layout = json.loads((LAYOUTS / 'bluerov2.json').read_text(encoding='utf-8'))
    pose = layout['configById']['3D!pose']['topics']['/odom']
    assert pose['visible'] and pose['type'] == 'axis'
    values = {p['value'] for c in layout['configById'].values() for p in c.get('paths', [])}
    n = len(yaml_thrusters())
    for topic in ('/thrusters/thrust', '/thrusters/setpoint'):
        assert {f'{topic}.effort[{i}]' for i in range(n)} <= values, topic
        assert f'{topic}.effort[{n}]' not in values
    assert {'/controller/error.position[3]', '/controller/error.position[4]'} <= values
    assert {f'/cmd_wrench.wrench.{a}.{x}' for a in ('force', 'torque') for x in 'xyz'} <= values


def yaml_thrusters() -> tuple[str, ...]:
    from rov_sim.vehicle import load_vehicle

    return load_vehicle(ROOT / 'config' / 'vehicles' / 'bluerov2_heavy.yaml').thruster_names


@pytest.mark.parametrize('name', foxglove_format.NAMES)
def test_the_foxglove_format_files_are_built_from_the_layouts(name: str) -> None:
    """``NAME.foxglove.json`` (the Foxglove app's format) is NAME.json converted with the
    SDK's layout model (``python test/foxglove/foxglove_format.py`` rebuilds it)."""
    committed = (LAYOUTS / f'{name}.foxglove.json').read_text(encoding='utf-8')
    assert committed == foxglove_format.text(name)
    assert json.loads(committed)['version'] == 1
