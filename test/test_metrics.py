import numpy as np
import pytest

from fjedr_ros.core.metrics import RunHealth

from fjedr_ros.core.metrics import IndexAccumulator, compute_indexes


def test_indexes_equal_hand_computation_on_a_known_signal():
    h = 0.01
    t = np.arange(0, 3001) * h
    e = np.where(t >= 15, 0.2 * np.sin(2 * np.pi * t), 5.0)[:, None]  # large outside the window
    v = np.where(t >= 20, 12.0, 3.0)[:, None]
    idx = compute_indexes(t, e, v, 12.0, h, (15.0, 30.0))
    inside = (t >= 15) & (t <= 30)
    assert idx['max_abs_e'][0] == pytest.approx(0.2, abs=1e-9)
    # the discrete RMS over the N = 1501 samples, T = N h; for 15 whole periods of 0.2 sin:
    # 0.2/sqrt(2)
    assert idx['rms_e'][0] == pytest.approx(0.2 / np.sqrt(2), rel=1e-3)
    assert idx['rms_e'][0] == pytest.approx(np.sqrt(np.mean(e[inside] ** 2)), rel=1e-12)
    assert idx['iae'][0] == pytest.approx(np.sum(np.abs(e[inside])) * h, rel=1e-12)
    assert idx['iae'][0] == pytest.approx(15 * 0.2 * 2 / np.pi, rel=1e-3)
    assert idx['peak_abs_v'][0] == 12.0
    assert idx['rms_v'][0] == pytest.approx(np.sqrt((500 * 9 + 1001 * 144) / 1501), rel=1e-12)
    assert idx['saturation_fraction'][0] == pytest.approx(1001 / 1501, rel=1e-12)


@pytest.mark.parametrize('blocks', [1, 7, 3001])
def test_the_windows_first_and_last_samples_count_and_nothing_beyond_them(blocks):
    """e and v peak at t = 30 s, the window's last sample, and at 15 s, its first, and are larger
    still just outside it (14.99 s and 30.01 s): max |e| and peak |v| are the edges' values, fed
    as one block, in blocks, or sample by sample."""
    h = 0.01
    t = np.arange(0, 3002) * h
    e, v = np.full((3002, 1), 0.01), np.full((3002, 1), 1.0)
    e[3000], v[3000] = -0.7, 9.0  # t = 30.00: the last sample inside
    e[1500], v[1500] = 0.5, -8.0  # t = 15.00: the first
    e[1499] = e[3001] = 3.0  # outside
    v[1499] = v[3001] = 11.0
    acc = IndexAccumulator(1, 12.0, h, (15.0, 30.0))
    for chunk in np.array_split(np.arange(len(t)), blocks):
        acc.update(t[chunk], e[chunk], v[chunk])
    result = acc.result()
    assert result['max_abs_e'] == [0.7] and result['peak_abs_v'] == [9.0]
    assert acc.count == 1501


def test_sample_by_sample_equals_block_accumulation():
    rng = np.random.default_rng(0)
    t = np.arange(0, 3001) * 0.01
    e, v = rng.normal(size=(3001, 2)), rng.uniform(-14, 14, (3001, 2))
    block = compute_indexes(t, e, v, 12.0, 0.01)
    acc = IndexAccumulator(2, 12.0, 0.01)
    for k in range(len(t)):
        acc.update(t[k], e[k], v[k])
    # both against the indexes written out with numpy over the window's samples
    w = (t >= 15 - 1e-9) & (t <= 30 + 1e-9)
    expected = {
        'max_abs_e': np.max(np.abs(e[w]), axis=0),
        'rms_e': np.sqrt(np.mean(e[w] ** 2, axis=0)),
        'iae': np.sum(np.abs(e[w]), axis=0) * 0.01,
        'peak_abs_v': np.max(np.abs(v[w]), axis=0),
        'rms_v': np.sqrt(np.mean(v[w] ** 2, axis=0)),
        'saturation_fraction': np.mean(np.abs(v[w]) >= 12.0, axis=0),
    }
    for key, values in expected.items():
        np.testing.assert_allclose(block[key], values, rtol=1e-12)
        np.testing.assert_allclose(acc.result()[key], values, rtol=1e-12)


def test_empty_window_is_an_error():
    acc = IndexAccumulator(1, 12.0, 0.01)
    acc.update(1.0, [0.1], [1.0])
    with pytest.raises(ValueError, match='window'):
        acc.result()


def test_a_missed_sample_does_not_rescale_the_whole_rms():
    """Samples fed one by one with their own intervals, as the metrics node does on a rig: with
    one sample of the window missing, e = 1 throughout gives what eq. (62) gives on every sample
    (the neighbour stands for both), where weighting the whole sum by the last interval (20 ms)
    made the RMS sqrt(2) times larger."""
    acc = IndexAccumulator(1, 12.0, 0.0, (15.0, 30.0))
    stamps = [k for k in range(1400, 3001) if k != 2999]  # sample 29.99 s never came
    previous = None
    for k in stamps:
        interval = 0.0 if previous is None else (k - previous) * 0.01
        acc.update(k * 0.01, [1.0], [0.0], interval=interval)
        previous = k
    r = acc.result()
    t = np.arange(1400, 3001) * 0.01
    full = compute_indexes(
        t, np.ones((len(t), 1)), np.zeros((len(t), 1)), 12.0, 0.01, (15.0, 30.0)
    )
    assert r['rms_e'][0] == pytest.approx(full['rms_e'][0], rel=1e-12)
    assert r['iae'][0] == pytest.approx(full['iae'][0], rel=1e-12)
    assert r['rms_e'][0] == pytest.approx(1.0, rel=1e-12)  # the RMS of a constant is that constant


def test_the_rms_of_a_constant_is_that_constant():
    """12 V held over the whole window (1501 samples of 15 <= t <= 30 s) has RMS 12 V, not the
    12.004 V that dividing by the window's 15 s gives; likewise for e."""
    t = np.arange(0, 3001) * 0.01
    idx = compute_indexes(
        t, np.full((3001, 1), -0.3), np.full((3001, 1), 12.0), 12.0, 0.01, (15.0, 30.0)
    )
    assert idx['rms_v'][0] == pytest.approx(12.0, rel=1e-12)
    assert idx['rms_v'][0] <= idx['peak_abs_v'][0]
    assert idx['rms_e'][0] == pytest.approx(0.3, rel=1e-12)


def test_samples_fed_one_by_one_from_the_first_of_a_run_equal_the_batch():
    """As the metrics node feeds them: the run's first sample has no interval (none came before it)
    and stands for the next one's, so a window that starts at t = 0 gives the batch's indexes."""
    rng = np.random.default_rng(1)
    t = np.arange(0, 1001) * 0.01
    e, v = rng.normal(size=(1001, 1)), rng.uniform(-14, 14, (1001, 1))
    batch = compute_indexes(t, e, v, 12.0, 0.01, (0.0, 10.0))
    stream = IndexAccumulator(1, 12.0, 0.0, (0.0, 10.0))
    for k in range(len(t)):
        stream.update(t[k], e[k], v[k], interval=0.0 if k == 0 else 0.01)
    for key, values in batch.items():
        np.testing.assert_allclose(stream.result()[key], values, rtol=1e-12)
    assert stream.result()['rms_e'][0] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-12)


def test_stale_command_episodes_are_counted_once_each_with_their_time():
    from fjedr_ros.core.metrics import StaleCommandEpisodes

    episodes = StaleCommandEpisodes()
    assert episodes.text() == ''
    held = [False, True, True, False, False, True, False, True, True, True]
    intervals = [0.0] + [0.01] * 9
    intervals[8] = 0.02  # a missed sample: that one stands for two periods
    for h, dt in zip(held, intervals):
        episodes.update(h, dt)
    assert episodes.episodes == 3 and episodes.samples == 6
    assert episodes.seconds == pytest.approx(0.01 * 5 + 0.02, abs=1e-12)
    said = 'the plant held 0 V for a stale command in 3 episode(s), 0.07 s'
    assert episodes.text().startswith(said)


def test_table1_marks_a_degraded_run_and_says_how_long():
    from fjedr_ros.core.metrics import INDEX_NAMES, RunHealth
    from fjedr_ros.reports.tables import format_table1_markdown

    indexes = {k: [0.1] for k in INDEX_NAMES}
    results = {'nominal': {'dafc': indexes, 'fat': indexes}}
    healthy = {('nominal', 'fat'): RunHealth(3001)}
    clean = format_table1_markdown(results, ['joint1'], 'dafc', healthy)
    assert '*' not in clean and 'stale' not in clean
    held = RunHealth(3001, stale_episodes=2, stale_seconds=0.104)
    marked = format_table1_markdown(results, ['joint1'], 'dafc', {('nominal', 'fat'): held})
    row = next(line for line in marked.splitlines() if 'max' in line)
    # FAT's value, the second column, not DAFC's
    assert row.count(' *') == 1 and row.index('0.1000 *') > row.index('0.1000 |')
    said = 'the plant held 0 V for a stale command: 2 episode(s), 0.104 s in all'
    assert f'FAT (proposed), nominal: {said}' in marked


@pytest.mark.parametrize(
    'health, reason',
    [
        (RunHealth(3001), None),
        (RunHealth(3001, stale_episodes=1, stale_seconds=0.3), 'stale command: 1 episode(s)'),
        (
            RunHealth(3001, stranger_episodes=2, stranger_seconds=7.1),
            'not among command_sources published commands: 2 episode(s), 7.1 s',
        ),
        (RunHealth(3001, commands_beyond_limit=1021), '1021 command(s) beyond the command limit'),
        (RunHealth(3001, late_samples=150), None),  # 5.0 %: at the threshold, not over it
        (RunHealth(3001, late_samples=151), '151 of 3001 samples had their commands late'),
        # a rig's missed samples held the duty before too: the same share, of all the samples
        (RunHealth(2951, late_samples=100, missed_samples=50), None),  # 150 of 3001
        (
            RunHealth(2950, late_samples=100, missed_samples=51),
            '151 of 3001 samples had their commands late or were missed (100 late, 51 missed',
        ),
        (RunHealth(2850, missed_samples=151), '151 of 3001 samples had their commands late or'),
    ],
)
def test_a_run_is_degraded_for_each_of_its_reasons_and_only_those(health, reason):
    reasons = health.reasons()
    assert health.degraded == (reason is not None)
    assert (reasons == []) if reason is None else (len(reasons) == 1 and reason in reasons[0])


def test_run_health_counts_each_hold_by_its_cause_and_takes_the_actuators_totals():
    from fjedr_ros.core.metrics import RunHealthAccumulator

    acc = RunHealthAccumulator()
    began = [
        acc.update(0.01, stale, strangers, beyond, late, missed)
        for stale, strangers, beyond, late, missed in [
            (False, False, 0, 0, 0),
            (True, False, 0, 0, 0),
            (True, False, 0, 1, 2),
            (False, True, 2, 1, 2),
            (False, True, 5, 1, 2),
            (False, False, 5, 3, 7),
        ]
    ]
    assert began == [False, True, False, True, False, False]
    assert acc.health() == RunHealth(
        6, 1, pytest.approx(0.02), 1, pytest.approx(0.02), 5, 3, missed_samples=7
    )
