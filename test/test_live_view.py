"""The live view (nodes/live_view.py, fjedr-experiment --live) against clients the project did not
write: @foxglove/ws-protocol's FoxgloveClient decoding with @foxglove/rosmsg2-serialization, as
the Foxglove app does (test/live_client/, installed by npm from its lock file), and a client that
does everything wrong."""

import json
import math
import shutil
import socket
import subprocess
import sys

import pytest

from conftest import REPO, single_link_from_urdf
from fjedr_ros.core.config import ExperimentConfig
from fjedr_ros.core.declarations.live_view import LIVE_VIEW_TOPICS
from fjedr_ros.recording.live import ros2msg_schema
from fjedr_ros.recording.topics import own_type

CLIENT = REPO / 'test' / 'live_client'
URDF = REPO / 'urdf' / 'single_link.urdf'


@pytest.fixture(scope='module')
def node_client():
    """The client's packages, installed exactly as the lock file pins them."""
    missing = [tool for tool in ('node', 'npm') if shutil.which(tool) is None]
    if missing:
        pytest.skip(
            f'the live view\'s client test needs {" and ".join(missing)} (Debian\'s '
            'nodejs and npm: `make system-packages` as root installs them)'
        )
    p = subprocess.run(
        ['npm', 'ci', '--no-audit', '--no-fund'],
        cwd=CLIENT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    return CLIENT


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _experiment(tmp_path, params, port, *args, out='run'):
    """fjedr-experiment of the FAT, nominal, unrecorded; the live view on port (None: none)."""
    live = ['--live', str(port)] if port is not None else []
    command = [
        sys.executable,
        '-m',
        'fjedr_ros.cli.experiment',
        '--json',
        '--params',
        str(params),
        '--controller',
        'fat',
        '--scenario',
        'nominal',
        *live,
        '--no-record',
        '--out',
        str(tmp_path / out),
        *args,
    ]
    return subprocess.Popen(
        command, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _node(script, *args):
    return subprocess.Popen(
        ['node', str(CLIENT / script), *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _finish(process, timeout=240):
    out, err = process.communicate(timeout=timeout)
    return process.returncode, out, err


def test_every_schema_the_live_view_serves_is_the_full_ros2msg_definition():
    """What a client decodes with: the type's fields and every type it uses, as foxglove_bridge
    gives them (`MSG: pkg/Type` sections)."""
    text = ros2msg_schema('fjedr_msgs/msg/ActuatorState').decode()
    first, *sections = text.split('=' * 80 + '\n')
    assert 'float64[] applied' in first and 'bool held_for_strangers' in first
    assert [s.splitlines()[0] for s in sections] == [
        'MSG: std_msgs/Header',
        'MSG: builtin_interfaces/Time',
    ]
    assert ros2msg_schema('std_msgs/msg/Float64').decode().strip() == 'float64 data'


def test_the_live_view_serves_only_the_projects_own_topics():
    """Its patterns match the run's topics, and each is served with the project's own type only."""
    from fnmatch import fnmatch

    served = [
        '/fjedr/joint_states',
        '/fjedr/joint1/applied_voltage',
        '/fat_controller/state',
        '/diagnostics',
        '/robot_description',
        '/fjedr/actuator',
    ]
    for topic in served:
        assert any(fnmatch(topic, p) for p in LIVE_VIEW_TOPICS), topic
        assert own_type(topic, ['joint1']) is not None, topic
    assert not any(fnmatch('/rosout', p) for p in LIVE_VIEW_TOPICS)
    assert own_type('/fjedr/somebody_elses', ['joint1']) is None  # never served


@pytest.mark.slow
@pytest.mark.realtime
def test_a_foxglove_client_decodes_the_arm_and_its_signals_while_the_run_goes(
    tmp_path, node_client
):
    """A real-time run of the single link from its URDF with --live: the official client,
    connected while it runs, is advertised each topic as cdr with its ros2msg schema and decodes
    every message it gets: the URDF on /robot_description (latched: it comes however late the
    client is), the joint states, the applied voltage within +-u_max, the controller's state.
    Whether the run kept time is measured by bench/realtime_loop.py, not judged here."""
    params = single_link_from_urdf(tmp_path, URDF.read_text())
    port = _free_port()
    run = _experiment(tmp_path, params, port, '--timing', 'realtime', '--duration', '8')
    topics = [
        '/robot_description',
        '/fjedr/joint_states',
        '/fjedr/joint1/applied_voltage',
        '/fat_controller/state',
        '/fjedr/actuator',
        '/tf',
    ]
    client = _node('client.mjs', f'ws://127.0.0.1:{port}', 200, *topics)
    try:
        code, out, err = _finish(run)
    finally:
        if run.poll() is None:
            run.kill()
    c_code, c_out, c_err = _finish(client, 60)
    # a loaded machine may degrade a real-time run; it must then say so (exit 3 with its reasons)
    from graph import real_time_status

    real_time_status(code, out + err)
    got = json.loads(c_out.strip().splitlines()[-1])
    assert got['connected'], c_err
    seen = got['topics']
    assert sorted(seen) == sorted(topics), (sorted(seen), c_err)
    for topic, s in seen.items():
        encodings = ('protobuf', 'protobuf') if topic == '/tf' else ('cdr', 'ros2msg')
        assert (s['encoding'], s['schemaEncoding']) == encodings, (topic, s)
        assert s['errors'] == 0 and s['count'] >= 1, (topic, s)
    assert seen['/robot_description']['schemaName'] == 'std_msgs/String'
    assert seen['/robot_description']['last']['data'] == URDF.read_text()
    joints = seen['/fjedr/joint_states']
    assert joints['schemaName'] == 'sensor_msgs/JointState' and joints['count'] >= 100, joints[
        'count'
    ]
    assert joints['last']['name'] == ['joint1'] and math.isfinite(joints['last']['position'][0])
    volts = seen['/fjedr/joint1/applied_voltage']
    assert volts['schemaName'] == 'std_msgs/Float64' and abs(volts['last']['data']) <= 12.0
    state = seen['/fat_controller/state']['last']
    assert state['controller'] == 'fat' and len(state['estimate']) == 1
    # the arm's frame: link1 turned about y by the joint's angle at that stamp (within what the
    # link moves between the joint state it was computed from and the last one decoded)
    frames = seen['/tf']
    assert frames['schemaName'] == 'foxglove.FrameTransforms' and frames['count'] >= 10, frames
    (link,) = frames['last']['transforms']
    assert (link['parent_frame_id'], link['child_frame_id']) == ('base_link', 'link1'), link
    turned = 2 * math.atan2(link['rotation']['y'], link['rotation']['w'])
    assert abs(link['rotation']['x']) < 1e-9 and abs(link['rotation']['z']) < 1e-9
    assert abs(turned - joints['last']['position'][0]) < 0.2, (turned, joints['last'])


@pytest.mark.slow
def test_a_client_that_does_everything_wrong_changes_nothing_in_a_lockstep_run(
    tmp_path, node_client
):
    """Garbage frames, no-such operations, a subscription to a channel that does not exist, and a
    flood of subscribe/unsubscribe, for the whole of a lock-step run with --live: its indexes are
    those of the same run without a live view to the bit, and the batch simulator's to 1e-9 (as
    the lock-step graph's are), and a good client beside it still decodes the joint states."""
    from fjedr_ros.core.simulation import run_experiment

    params = single_link_from_urdf(tmp_path, URDF.read_text())
    port = _free_port()
    bad = _node('bad_client.mjs', f'ws://127.0.0.1:{port}', 200)
    good = _node('client.mjs', f'ws://127.0.0.1:{port}', 200, '/fjedr/joint_states')
    run = _experiment(tmp_path, params, port, '--duration', '20')
    try:
        code, out, err = _finish(run)
    finally:
        if run.poll() is None:
            run.kill()
    _, bad_out, _ = _finish(bad, 60)
    _, good_out, good_err = _finish(good, 60)
    assert code == 0, out[-2000:] + err[-3000:]
    sent = json.loads(bad_out.strip().splitlines()[-1])
    assert sent['connections'] >= 1 and sent['garbage'] >= 30 and sent['flood'] > 0, sent
    got = json.loads(good_out.strip().splitlines()[-1])
    assert got['topics'].get('/fjedr/joint_states', {}).get('count', 0) >= 1, (got, good_err)
    assert got['topics']['/fjedr/joint_states']['errors'] == 0
    result = json.loads(out.strip().splitlines()[-1])['results']['nominal']['fat']
    _, batch, _ = run_experiment(ExperimentConfig.from_files([params]), 'fat', 20.0)
    for index in ('max_abs_e', 'rms_e', 'iae'):
        assert result[index][0] == pytest.approx(batch[index][0], rel=1e-9, abs=1e-12), index
    alone_code, alone_out, alone_err = _finish(
        _experiment(tmp_path, params, None, '--duration', '20', out='alone')
    )
    assert alone_code == 0, alone_err[-3000:]
    without = json.loads(alone_out.strip().splitlines()[-1])['results']['nominal']['fat']
    assert result == without  # every index, to the bit


LAYOUT = REPO / 'params' / 'foxglove_layout.json'


def _layout_paths(layout):
    """Every message path the layout's panels show: (panel, path)."""
    for panel, config in layout['configById'].items():
        for p in config.get('paths', []):
            yield panel, p['value']
        for key in ('topicPath', 'topicToRender'):
            if key in config:
                yield panel, config[key]
        for layer in config.get('layers', {}).values():
            if layer.get('sourceType') == 'topic':
                yield panel, layer['topic']
        for topic in config.get('topics', {}):
            yield panel, topic


def _mosaic_leaves(node):
    if isinstance(node, str):
        return [node]
    return _mosaic_leaves(node['first']) + _mosaic_leaves(node['second'])


def test_the_shipped_foxglove_layout_shows_only_what_the_live_view_serves():
    """params/foxglove_layout.json: every panel placed, and every message path in it names a topic
    the live view serves (with the project's own type, or the arm's frames) and fields its type
    has, down to the last (an index or a math modifier such as @negative after a field is the
    panel's). A renamed field or topic fails here, not in front of the rig."""
    from fnmatch import fnmatch

    from fjedr_ros.recording.bags import typestore
    from fjedr_ros.recording.live import FRAMES

    layout = json.loads(LAYOUT.read_text())
    assert sorted(_mosaic_leaves(layout['layout'])) == sorted(layout['configById'])
    store = typestore()
    paths = list(_layout_paths(layout))
    assert len(paths) >= 12, paths
    shown = set()
    for panel, path in paths:
        topic, _, fields = path.partition('.')
        shown.add(topic)
        if topic == FRAMES:
            assert not fields, (panel, path)
            continue
        assert any(fnmatch(topic, p) for p in LIVE_VIEW_TOPICS), (panel, path)
        msgtype = own_type(topic, ['joint1'])
        assert msgtype is not None, (panel, path)
        for field in fields.split('.') if fields else []:
            if field.startswith('@'):
                break  # a math modifier: the rest is the panel's
            name = field.split('[')[0]
            defined = dict(store.fielddefs[msgtype][1])
            assert name in defined, (panel, path, name, sorted(defined))
            kind, detail = defined[name]
            if kind.name == 'NAME':
                msgtype = detail
            elif kind.name in ('SEQUENCE', 'ARRAY') and '[' not in field:
                break
    # the panels: the arm, q and q_d, e, v with +-u_max, the estimate, indexes, diagnostics
    assert {
        '/robot_description',
        '/tf',
        '/fjedr/joint_states',
        '/fjedr/reference',
        '/fjedr/actuator',
        '/fat_controller/state',
        '/fjedr/indexes',
        '/diagnostics',
    } <= shown, shown


def test_a_live_view_whose_port_is_taken_says_so_naming_the_parameter(tmp_path):
    """Another program on the port: exit 2, the parameter and what to do named, no traceback."""
    with socket.socket() as held:
        held.bind(('127.0.0.1', 0))
        held.listen()
        port = held.getsockname()[1]
        p = subprocess.run(
            [
                sys.executable,
                '-m',
                'fjedr_ros.nodes.live_view',
                '--ros-args',
                '-p',
                f'live_view:port:={port}',
                '-p',
                'live_view:joint_names:=[joint1]',
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert p.returncode == 2, p.stdout + p.stderr
    assert f"parameter 'live_view.port' is {port} on 127.0.0.1" in p.stderr, p.stderr
    assert (
        'another port (fjedr-experiment --live PORT)' in p.stderr and 'Traceback' not in p.stderr
    )


def test_fjedr_experiment_refuses_a_live_port_out_of_range(tmp_path):
    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--live',
            '70000',
            '--out',
            str(tmp_path / 'run'),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2 and '--live: the port is 0..65535' in p.stderr, p.stderr
