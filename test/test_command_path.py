"""The command path without DDS: CommandGate (what may be applied, and the stale-command timeout),
StampPairer (a state with the reference of its stamp), AppliedReports (the actuator's report of
the interval before a step) and ArrivalWatch (a state that came too late
to answer)."""

import numpy as np
import pytest

from fjedr_ros.core.arrival import ArrivalWatch, samples_on_its_way
from fjedr_ros.core.command_gate import BeyondLimit, CommandGate, Rejection, check_command
from fjedr_ros.core.pairing import AppliedReports, StampPairer
from fjedr_ros.core.stamps import AHEAD_TOLERANCE_NS, StampGate, Verdict
from fjedr_ros.core.streaming import StreamingHistogram, periods_skipped

MS = 1_000_000


@pytest.mark.parametrize(
    'value, reason',
    [
        (float('nan'), Rejection.NON_FINITE),
        (float('inf'), Rejection.NON_FINITE),
        ('3', None),
        ('volts', Rejection.NON_FINITE),
        (None, Rejection.NON_FINITE),
        (100.0, None),
        (100.5, None),  # beyond a limit: applied, saturated (the gate counts it)
        (-1e308, None),
    ],
)
def test_a_command_is_rejected_for_its_own_reason(value, reason):
    rejected = check_command(value)
    assert (rejected.reason if rejected else None) == reason


def test_an_arm_command_must_name_each_joint_once():
    gate = CommandGate(['a', 'b'], 100.0, 0.05)
    assert gate.check_arm_command(['b', 'a'], [1.0, 2.0]) == {1: 1.0, 0: 2.0}
    for names, effort, field in (
        (['a'], [1.0], 'name'),
        (['a', 'a'], [1.0, 2.0], 'name'),
        (['a', 'c'], [1.0, 2.0], 'name'),
        (['a', 'b'], [1.0], 'effort'),
        (['a', 'b'], [1.0, float('nan')], 'effort[1]'),
    ):
        rejected = gate.check_arm_command(names, effort)
        assert rejected.field == field, (names, effort)
    assert gate.check_arm_command(['a', 'b'], [1.0, 2.0, 3.0]).reason is Rejection.MALFORMED


def test_rejections_are_counted_by_reason_and_never_change_the_commands():
    gate = CommandGate(['a'], 12.0, 0.05)
    gate.accept(gate.check_joint_command(0, 5.0), 0)
    for value in (float('nan'), 'volts', None):
        gate.reject(gate.check_joint_command(0, value))
    assert dict(gate.rejections) == {'non_finite': 3}
    np.testing.assert_array_equal(gate.current(10 * MS)[0], [5.0])


def test_a_finite_command_beyond_the_limit_is_applied_and_counted():
    """Saturated by the amplifier as any command (eq. 3), not refused: refusing one held 0 V while
    the error grew (docs/hiccups.md). Counted, with its size, so that the run is marked."""
    gate = CommandGate(['a', 'b'], 1000.0, 0.05)
    steps = (({0: 5.0, 1: -2.0}, 0), ({0: 1500.0, 1: 999.0}, 10 * MS), ({1: -8046.0}, 20 * MS))
    for values, now in steps:
        effort = [values.get(0, 1500.0), values.get(1, -8046.0)]
        checked = gate.check_arm_command(['a', 'b'], effort)
        assert isinstance(checked, dict)
        gate.accept(checked, now)
    np.testing.assert_array_equal(gate.current(25 * MS)[0], [1500.0, -8046.0])
    assert gate.beyond_limit_count == 3 and gate.largest_beyond_limit == 8046.0
    assert not gate.rejections


def test_with_cut_a_command_beyond_the_limit_gives_that_joint_0_V():
    gate = CommandGate(['a', 'b'], 1000.0, 0.05, BeyondLimit.CUT)
    gate.accept({0: 1500.0, 1: 7.0}, 0)
    np.testing.assert_array_equal(gate.current(MS)[0], [0.0, 7.0])
    gate.accept({0: -999.0}, 2 * MS)
    np.testing.assert_array_equal(gate.current(3 * MS)[0], [-999.0, 7.0])
    assert gate.beyond_limit_count == 1


def test_a_stale_command_times_out_to_zero_volts_once_and_resumes():
    gate = CommandGate(['a', 'b'], 12.0, 0.05)
    assert gate.current(0) == (pytest.approx(np.zeros(2)), True)  # nothing valid yet: 0 V
    gate.accept({0: 3.0, 1: -4.0}, 100 * MS)
    u, began = gate.current(150 * MS)  # 50 ms: not yet stale
    np.testing.assert_array_equal(u, [3.0, -4.0])
    assert not began
    u, began = gate.current(151 * MS)
    np.testing.assert_array_equal(u, [0.0, 0.0])
    assert began and gate.timed_out
    assert gate.current(200 * MS)[1] is False  # the same episode
    assert gate.accept({1: 1.0}, 210 * MS) is True  # it ends
    np.testing.assert_array_equal(gate.current(220 * MS)[0], [3.0, 1.0])
    np.testing.assert_array_equal(gate.current(999 * MS, timeout_applies=False)[0], [3.0, 1.0])


def test_a_hold_names_the_commands_that_came_and_were_not_applied_since_the_latest_valid_one():
    """A hold after commands that were refused says so (they came, for a cause); one after
    commands that stopped says nothing more; a valid command clears the count."""
    gate = CommandGate(['a'], 12.0, 0.05)
    gate.accept({0: 1.0}, 0)
    assert gate.refusals_since_valid() == ''  # the commands just stopped
    gate.reject(check_command(float('nan')))
    gate.refuse('late_on_its_way')
    gate.refuse('late_on_its_way')
    assert gate.refusals_since_valid() == (
        ' (since the latest valid one, commands came but were not applied: '
        '2 late on its way, 1 non finite)'
    )
    assert gate.rejections == {'non_finite': 1}  # a refusal of the node's own is not a rejection
    gate.accept({0: 2.0}, 60 * MS)
    assert gate.refusals_since_valid() == ''


def test_a_zero_timeout_never_times_out():
    gate = CommandGate(['a'], 12.0, 0.0)
    gate.accept({0: 2.0}, 0)
    assert gate.current(10**15) == (pytest.approx([2.0]), False)


def test_lock_step_pairs_each_state_with_the_reference_of_its_stamp():
    pairer = StampPairer(exact=True)
    pairer.add_state(10, 's10')
    pairer.add_state(20, 's20')
    assert pairer.ready(None) == []  # no reference yet: the states wait
    pairer.add_reference(20, 'r20')
    assert pairer.ready(None) == [(20, 's20', 'r20')]  # 10's reference will not come after 20's
    assert pairer.states == {}
    pairer.add_reference(30, 'r30')
    pairer.add_reference(15, 'r15')  # older than what was answered: dropped
    pairer.add_state(30, 's30')
    assert pairer.ready(20) == [(30, 's30', 'r30')]
    assert pairer.references == {}


def test_real_time_pairs_each_state_with_the_latest_reference():
    pairer = StampPairer(exact=False)
    pairer.add_state(10, 's10')
    assert pairer.ready(None) == []
    pairer.add_reference(5, 'r5')
    pairer.add_reference(7, 'r7')
    pairer.add_state(20, 's20')
    assert pairer.ready(None) == [(10, 's10', 'r7'), (20, 's20', 'r7')]


def test_lock_step_hands_out_one_pair_at_a_time_when_asked():
    pairer = StampPairer(exact=False)
    pairer.add_reference(5, 'r5')
    for k in (10, 20):
        pairer.add_state(k, f's{k}')
    assert pairer.ready(None, most=1) == [(10, 's10', 'r5')]
    assert pairer.ready(10, most=1) == [(20, 's20', 'r5')]


def test_lock_step_waits_for_the_report_of_the_interval_just_passed():
    """A step at 20 after one at 10 is given the report of 10 (the voltage over 10-20), as the
    batch simulator gives it: it waits for it, not taking the older one it has."""
    reports = AppliedReports(exact=True)
    assert reports.ready(None) and reports.before(0) is None  # the first step: nothing to wait for
    reports.add(0, [1.0])
    assert not reports.ready(10)  # stepped on 10: its report is not in yet
    assert reports.before(20) == (0, [1.0])  # what a step would get now: the wrong interval
    reports.add(10, [2.0])
    assert reports.ready(10) and reports.before(20) == (10, [2.0])


def test_lock_step_stops_waiting_for_a_report_that_was_lost():
    """The plant publishes a waiting state again after a second without commands: a report still
    missing then was lost, and the step goes on with the latest one rather than never."""
    reports = AppliedReports(exact=True)
    reports.add(0, [1.0])
    reports.add(10, [2.0])
    assert not reports.state_again(10)  # not waiting: nothing to give up
    assert not reports.ready(20)
    assert reports.state_again(20)
    assert reports.ready(20) and reports.before(30) == (10, [2.0])
    assert not reports.ready(30)  # the next step waits again


def test_real_time_takes_the_latest_report_before_the_step_and_never_waits():
    reports = AppliedReports(exact=False, keep=3)
    assert reports.ready(10)
    for k, v in ((0, 0.5), (10, 1.5), (20, 2.5), (30, 3.5)):
        reports.add(k, [v])
    assert sorted(reports.reports) == [10, 20, 30]  # bounded
    assert reports.before(30) == (20, [2.5])  # not its own sample's, which is its interval's
    assert reports.before(10) is None


def test_unanswered_states_are_bounded():
    pairer = StampPairer(exact=True, keep=100)
    for k in range(250):
        pairer.add_state(k, k)
    pairer.ready(None)
    assert sorted(pairer.states) == list(range(150, 250))


# -- which stamps a node believes (core/stamps.py) ----------------------------------------------
S = 1_000_000_000  # ns per second
H = 10_000_000  # a 10 ms sample


def test_a_stamp_far_ahead_of_the_clock_is_rejected_and_never_becomes_the_latest():
    gate = StampGate()
    assert [gate.check(k * H, k * H) for k in range(3)] == [Verdict.NEW] * 3
    assert gate.check(2_000_000_000 * S, 3 * H) is Verdict.AHEAD  # the forged sample of #15
    assert gate.latest == 2 * H
    assert gate.check(3 * H, 3 * H) is Verdict.NEW  # the real ones go on
    assert gate.check(3 * H + AHEAD_TOLERANCE_NS + 1, 3 * H) is Verdict.AHEAD
    assert (
        gate.check(3 * H + AHEAD_TOLERANCE_NS, 3 * H) is Verdict.NEW
    )  # the tolerance itself is in
    assert gate.check(2**31 * S, 2**31 * S) is Verdict.AHEAD  # beyond builtin_interfaces/Time


def test_the_ahead_tolerance_is_twice_the_longest_sample_period():
    """The documented tolerance (core/stamps.py): a reference a period ahead, its /clock in
    flight behind it, for the longest period a file may set. A stamp 3 s ahead is no sample of
    this run, whatever its period: a tolerance widened to 2000 s took it (bench/mutations.py)."""
    from fjedr_ros.core.shared_params import SAMPLE_PERIOD

    assert AHEAD_TOLERANCE_NS == round(2 * SAMPLE_PERIOD.validation.le * S)
    assert StampGate().check(3 * S, 0) is Verdict.AHEAD
    assert StampGate().check(2 * S, 0) is Verdict.NEW


def test_repeats_and_stamps_behind_are_told_apart():
    gate = StampGate()
    for k in range(5):
        gate.check(k * H, k * H)
    assert gate.check(4 * H, 4 * H) is Verdict.REPEAT
    assert gate.check(2 * H, 4 * H) is Verdict.BEHIND
    assert gate.latest == 4 * H


def test_one_that_slipped_through_is_left_behind_after_three_consistent_stamps():
    """A forged stamp within the tolerance is believed; the real stamps after it are behind it and
    increase: after three of them the gate follows them again."""
    gate = StampGate()
    gate.check(0, 0)
    assert gate.check(S, 0) is Verdict.NEW  # 1 s ahead: slips through
    assert [gate.check(k * H, k * H) for k in (1, 2)] == [Verdict.BEHIND] * 2
    assert gate.check(3 * H, 3 * H) is Verdict.RESYNC and gate.latest == 3 * H
    assert gate.check(4 * H, 4 * H) is Verdict.NEW
    # not consistent (going back again) restarts the count
    gate.check(S, 4 * H)
    assert [gate.check(s, 6 * H) for s in (5 * H, 4 * H, 5 * H)] == [Verdict.BEHIND] * 3
    assert gate.check(6 * H, 6 * H) is Verdict.RESYNC


def test_a_clock_that_went_back_resynchronises_at_once():
    """Sim time restarted (a new plant): the node's clock is now far behind the latest stamp."""
    gate = StampGate()
    for k in range(500):
        gate.check(k * H, k * H)
    assert gate.check(0, 0) is Verdict.RESYNC and gate.latest == 0
    assert gate.check(H, H) is Verdict.NEW


def test_streaming_quantiles_are_within_a_bin_of_numpy_and_the_memory_is_fixed():
    """The real-time plant's latencies and periods over a run that never ends (#15: two lists grew
    by about 350 MB a day)."""
    rng = np.random.default_rng(3)
    values = rng.lognormal(mean=np.log(500e3), sigma=0.8, size=200_000)  # ns, about 0.5 ms
    hist = StreamingHistogram()
    size = hist.counts.nbytes
    for v in values:
        hist.add(v)
    assert hist.counts.nbytes == size and hist.count == len(values) and hist.max == values.max()
    for q in (0.5, 0.9, 0.99):
        assert hist.quantile(q) == pytest.approx(np.quantile(values, q), rel=0.011)


def test_a_timer_late_by_whole_periods_counts_them_skipped_and_jitter_none():
    """rcl calls a late timer once and schedules its next call on its grid: after a 0.3 s stall at
    10 ms the next call is 31 periods past the one scheduled before, 30 skipped, which a sample
    clock counting ticks never saw. A tick late by most of a period still leaves the next call one
    period on: none skipped (counted from the ticks' own times, a tick 1.6 h after the one before
    would have been one). The instants are read beside rcl's, microseconds off the grid."""
    h, start = 10_000_000, 1_734_000_000_123_456_789
    due = [start + k * h for k in (1, 2, 3, 5, 36)]
    read = [d + off for d, off in zip(due, (3_000, -2_000, 40_000, 0, 1_000))]
    skipped = [periods_skipped(a, b, h) for a, b in zip(read, read[1:])]
    assert skipped == [0, 0, 1, 30]
    assert periods_skipped(read[0], read[0], h) == 0  # the same call read twice: none


def test_a_restarted_sim_time_resynchronises_at_once_even_for_a_short_run():
    """A lock-step plant restarted after 1 s (less than the tolerance): the node's own clock went
    back, so the first stamp of the new run is followed, not left waiting for two more (the
    lock-step plant would only ever announce that one again)."""
    gate = StampGate()
    for k in range(101):
        gate.check(k * H, k * H)
    assert gate.check(0, S) is Verdict.BEHIND  # the new run's first state, before its /clock
    assert gate.check(0, 0) is Verdict.RESYNC  # announced again, the clock now back at 0


def test_command_sources_name_who_may_drive_and_everyone_else_is_a_stranger():
    from fjedr_ros.core.command_sources import CommandSources, Matched, TopicJudge, Writer
    from fjedr_ros.core.errors import ParameterError

    assert not CommandSources().enforced  # not set: any node drives (and is told so)
    sources = CommandSources(['fat_controller', '/lab/dafc_controller'])
    assert sources.enforced and sources.allowed == ('/fat_controller', '/lab/dafc_controller')
    # judged as the actuator judges (TopicJudge): the same name in another namespace, or a node
    # the graph cannot name yet, is a stranger
    for other in ('/lab/fat_controller', '/_NODE_NAME_UNKNOWN_'):
        judge = TopicJudge(sources, 200)
        fat = Writer('/fat_controller', (1,))
        judge.pin([fat], Matched(total=1, current=1))
        assert judge.admits(1000)
        judge.observe(2000, [fat, Writer(other, (2,))], Matched(total=2, current=2))
        assert not judge.admits(2000) and judge.holding(2000), other
    for bad in ('fat controller', '/fat_controller/', '', '/9lives'):
        with pytest.raises(ParameterError, match='command_sources'):
            CommandSources([bad])


def _judge(quarantine=200):
    from fjedr_ros.core.command_sources import CommandSources, Matched, TopicJudge, Writer

    fat, stray = Writer('/fat_controller', (1,)), Writer('/stray', (2,))
    judge = TopicJudge(CommandSources(['/fat_controller']), quarantine)
    judge.pin([fat], Matched(total=1, current=1))
    return judge, fat, stray, Matched


def test_a_stranger_stops_every_command_received_while_it_is_there_and_for_the_quarantine():
    judge, fat, stray, Matched = _judge(quarantine=200)
    judge.observe(1000, [fat], Matched(1, 1))
    assert judge.admits(999) and not judge.holding(1000)
    judge.observe(2000, [fat, stray], Matched(2, 2))
    assert judge.cause == '/stray' and judge.holding(2000)
    assert not judge.admits(1999) and not judge.admits(2001)  # received before or after: refused
    judge.observe(3000, [fat], Matched(2, 1))  # it left: the quarantine runs from this look
    assert not judge.admits(2500)  # queued while it was there, taken after: refused
    assert not judge.admits(3200) and judge.holding(3200)
    assert judge.admits(3201) and not judge.holding(3201)


def test_a_second_node_under_the_allowed_name_is_a_stranger_and_the_pinned_one_drives_after():
    from fjedr_ros.core.command_sources import Writer

    judge, fat, _, Matched = _judge()
    impostor = Writer('/fat_controller', (9,))
    judge.observe(1000, [fat, impostor], Matched(2, 2))
    assert judge.cause == 'two nodes named /fat_controller' and not judge.admits(1000)
    judge.observe(2000, [impostor], Matched(2, 1))  # the pinned one left, the impostor did not
    assert judge.holding(10**6) and not judge.admits(10**6)
    judge.observe(3000, [], Matched(2, 0))
    assert judge.admits(3201)


def test_a_stranger_that_came_and_went_between_two_looks_is_caught_by_the_matched_count():
    """Hit and run: it matched, published and left before the graph was read; its commands are
    still queued. The reader's cumulative count rose: everything received until the quarantine
    after this look is refused."""
    judge, fat, _, Matched = _judge(quarantine=200)
    judge.observe(5000, [fat], Matched(total=2, current=1))
    assert 'did not name' in judge.cause
    assert not judge.admits(4000) and not judge.admits(5200) and judge.admits(5201)
    judge.observe(6000, [fat], Matched(total=2, current=1))  # nothing new: nothing held
    assert judge.admits(6000)


def test_a_writer_matched_before_the_graph_lists_it_is_a_stranger():
    judge, fat, _, Matched = _judge()
    judge.observe(1000, [fat], Matched(total=2, current=2))
    judge.observe(1100, [fat], Matched(total=2, current=2))
    assert not judge.admits(1100) and judge.holding(10**9)


def test_an_allowed_node_that_comes_after_the_start_is_pinned_when_alone_and_not_after():
    from fjedr_ros.core.command_sources import CommandSources, Matched, TopicJudge, Writer

    judge = TopicJudge(CommandSources(['/fat_controller']), 200)
    judge.pin([], Matched(0, 0))
    fat = Writer('/fat_controller', (1,))
    judge.observe(1000, [fat], Matched(1, 1))
    assert judge.admits(1000) and judge.pinned == {'/fat_controller': (1,)}
    twins = TopicJudge(CommandSources(['/fat_controller']), 200)
    twins.pin([fat, Writer('/fat_controller', (2,))], Matched(2, 2))
    twins.observe(1000, [fat, Writer('/fat_controller', (2,))], Matched(2, 2))
    assert twins.pinned == {} and twins.cause == 'two nodes named /fat_controller'
    assert not twins.admits(1000)


def test_its_own_writer_seen_before_its_name_is_no_stranger_once_the_start_pins_it():
    """Before the start the graph may list the controller's writer with rmw's unknown name: a
    stranger then, but once the start pins that GID under the allowed name the run starts with
    nothing held. A stranger of another name seen before the start still holds."""
    from fjedr_ros.core.command_sources import CommandSources, Matched, TopicJudge, Writer

    unnamed = Writer('_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_', (1,))
    fat = Writer('/fat_controller', (1,))
    judge = TopicJudge(CommandSources(['/fat_controller']), 200)
    judge.observe(1000, [unnamed], Matched(1, 1))
    assert judge.holding(1000)
    assert judge.cause == 'a writer whose node the graph had not named yet'
    judge.observe(1100, [fat], Matched(1, 1))  # named: the quarantine would run to 1300
    assert judge.holding(1200)
    judge.pin([fat], Matched(1, 1))
    assert judge.admits(1200) and not judge.holding(1200) and judge.cause == ''
    other = TopicJudge(CommandSources(['/fat_controller']), 200)
    other.observe(1000, [unnamed, Writer('/stray', (2,))], Matched(2, 2))
    other.observe(1100, [fat], Matched(2, 1))
    other.pin([fat], Matched(2, 1))
    assert other.holding(1200) and not other.admits(1200)


def test_a_bad_command_source_stops_the_files_naming_the_field():
    from conftest import SINGLE_LINK
    from fjedr_ros.core.config import ExperimentConfig
    from fjedr_ros.core.errors import ParameterError

    bad = {'plant_simulator': {'command_sources': ['fat controller']}}
    with pytest.raises(ParameterError, match="plant_simulator.command_sources' 'fat controller'"):
        ExperimentConfig.from_files([SINGLE_LINK], bad)


def _feed(watch, samples):
    """(stamp ns, received ns) pairs -> the arrivals."""
    return [watch.arrived(stamp, received) for stamp, received in samples]


def test_arrivals_at_a_steady_delay_on_another_clock_are_never_late():
    """The receiving machine's clock is 1234 s off the plant's, the link 2 ms +- 1 ms: nothing is
    late and there is no gap (only changes of the delay mean anything)."""
    offset = 1234 * 10**9
    jitter = [0, 1, 2, 1, 0, 2] * 50
    samples = [(k * 10 * MS, k * 10 * MS + offset + (2 + jitter[k] - 1) * MS) for k in range(300)]
    arrivals = _feed(ArrivalWatch(0.05), samples)
    assert not any(a.late for a in arrivals)
    assert all(a.gap is None for a in arrivals)
    assert max(a.late_ns for a in arrivals) == 2 * MS


def test_the_states_held_back_by_a_link_down_are_late_and_the_gap_is_named():
    """The link down from t = 1.0 to 1.5 s: the plant's samples of that half second come all at
    once when it returns, then on time again. Those more than 50 ms late are not to be answered
    (the first ones of the burst), the pause is one gap named by its stamps, and the samples
    after the burst are on time."""
    h = 10 * MS
    samples = [(k * h, k * h + 2 * MS) for k in range(100)]  # t < 1.0 s, on time
    back = 1500 * MS + 2 * MS
    samples += [(k * h, back + (k - 100) * MS // 10) for k in range(100, 151)]  # the burst
    samples += [(k * h, k * h + 2 * MS) for k in range(151, 200)]  # on time again
    watch = ArrivalWatch(0.05)
    arrivals = _feed(watch, samples)
    late = [k for k, a in enumerate(arrivals) if a.late]
    # sample k of the burst came at 1.502 s + (k - 100) * 0.1 ms: late by about 1.5 s - 9.9 ms * k
    # beyond the usual 2 ms, more than 50 ms up to k = 145
    assert late == list(range(100, 146))
    gaps = [a.gap for a in arrivals if a.gap is not None]
    assert len(gaps) == 1 and watch.gaps == 1
    assert (gaps[0].after_ns, gaps[0].until_ns) == (99 * h, 100 * h)
    assert gaps[0].seconds == pytest.approx(0.51, abs=1e-9)
    assert 'no joint state for 0.510 s' in gaps[0].describe()
    assert watch.late_samples == 46


def test_a_state_on_time_whose_answer_is_ready_late_is_not_answered():
    """In real time a state can come a little under the limit late and its step then take a few
    ms more (or be descheduled). The answer is judged against the usual delay too, when it
    is ready: 2 ms usual, ready 40 ms after its state came is within the 50 ms limit, 60 ms is
    not; lock-step (limit 0) judges nothing, nor the first sample (not on the real-time clock)."""
    h = 10 * MS
    watch = ArrivalWatch(0.05)
    _feed(watch, [(k * h, k * h + 2 * MS) for k in range(100)])
    stamp = 99 * h
    assert not watch.late_answer(stamp, stamp + 2 * MS + 40 * MS)
    assert not watch.late_answer(stamp, stamp + 2 * MS + 50 * MS)
    assert watch.late_answer(stamp, stamp + 2 * MS + 60 * MS)
    assert watch.late_answers == 1 and watch.late_samples == 0
    assert not watch.late_answer(0, 10**9)
    lock_step = ArrivalWatch(0.0)
    _feed(lock_step, [(k * h, k * h + 2 * MS) for k in range(10)])
    assert not lock_step.late_answer(9 * h, 9 * h + 10**9)


def test_an_arrival_limit_of_zero_watches_nothing():
    """Lock-step: the plant waits for every command, nothing is ever too late."""
    watch = ArrivalWatch(0.0)
    arrivals = _feed(watch, [(0, 0), (10 * MS, 5 * 10**9)])
    assert not watch.active and not any(a.late or a.gap for a in arrivals)


def test_a_plant_clock_falling_behind_the_wall_clock_does_not_make_samples_late():
    """A real-time plant 0.1 % slow (its clock loses 1 ms a second): after 100 s the delay grew
    by 100 ms, twice the limit, yet against the last 2 s no sample is late."""
    samples = [(k * 10 * MS, k * 10 * MS * 1001 // 1000 + 2 * MS) for k in range(10000)]
    arrivals = _feed(ArrivalWatch(0.05), samples)
    assert not any(a.late for a in arrivals)
    assert max(a.late_ns for a in arrivals) <= 2 * MS


def test_a_plant_clock_that_loses_periods_at_once_makes_one_sample_late_not_two_seconds():
    """The plant's process descheduled 0.2 s at t = 3 s: its timer skips the periods it missed, so
    its clock is 0.2 s behind from then on, and its samples come at the usual pace. The first of
    them is late (its command is not sent) and the pause a gap; the next ones are the new usual
    delay, answered (before, all of the window's 2 s were late: a 1.9 s hold at 0 V)."""
    h = 10 * MS
    samples = [(k * h, k * h + 2 * MS) for k in range(300)]
    samples += [(k * h, k * h + 202 * MS) for k in range(300, 800)]
    watch = ArrivalWatch(0.05)
    arrivals = _feed(watch, samples)
    assert [k for k, a in enumerate(arrivals) if a.late] == [300]
    assert [k for k, a in enumerate(arrivals) if a.gap] == [300] and watch.rebased == 1
    # a burst after a link cut is no new pace: each of its samples stays late (the test above)


def test_the_first_sample_offered_while_the_plant_waits_makes_nothing_late():
    """A real-time plant publishes sample 0 every 0.5 s until it is answered and starts its
    clock only then (1.2 s later here): the samples after it are on time, no gap is said."""
    start = 1200 * MS
    samples = [(0, 2 * MS), (0, 502 * MS), (0, 1002 * MS)]
    samples += [(k * 10 * MS, start + k * 10 * MS + 2 * MS) for k in range(1, 300)]
    watch = ArrivalWatch(0.05)
    arrivals = _feed(watch, samples)
    assert not any(a.late or a.gap for a in arrivals)
    assert watch.late_samples == 0 and watch.gaps == 0


def test_a_command_that_was_on_its_way_while_samples_went_out_answers_one_the_plant_left():
    """The plant's way back judged in its own samples (a std_msgs/Float64 command names none):
    commands sent 1 ms after each sample, on their way 1 ms as usual, on the sender's clock
    1234 s off the plant's. One held up 80 ms while the plant went on publishing (its queued
    ticks on a loaded machine): 8 samples went out on its way, more than a 50 ms timeout's 5,
    so it answers a sample the plant has left. The same 80 ms with the plant's process stopped,
    publishing nothing meanwhile: none went out, it still answers the plant's latest sample.
    A command on time: none."""
    h, offset = 10 * MS, 1234 * 10**9
    sent = [k * h + MS for k in range(60)]
    watch = ArrivalWatch(0.05)
    for k in range(50):  # received on the plant's clock: the offset off, 1 ms on the way
        assert watch.arrived(offset + sent[k], sent[k] + MS).late_ns == 0
    published = [k * h for k in range(60)]
    received = sent[50] + 80 * MS
    late_ns = watch.arrived(offset + sent[50], received).late_ns
    assert late_ns == 79 * MS
    assert samples_on_its_way(published, received, late_ns) == 8
    stopped = [k * h for k in range(51)] + [received + MS + k * h for k in range(9)]
    assert samples_on_its_way(stopped, received, late_ns) == 0
    on_time = sent[51] + MS
    assert (
        samples_on_its_way(published, on_time, watch.arrived(offset + sent[51], on_time).late_ns)
        == 0
    )


def test_a_resynchronisation_says_whether_the_clock_went_back_or_a_stamp_jumped_ahead():
    """The controller follows the stamps again in two cases, and its log must say which: the
    plant restarted (its clock went back), or the last stamp it used had slipped ahead of the
    clock (a forged one within the tolerance), once logged as "went back" too."""
    from fjedr_ros.core.stamps import resync_reason

    # a stamp 1 s ahead used at clock 0.01 s; the real ones, behind it, followed at 0.04 s
    jumped = resync_reason(S, H, 3 * H, 4 * H)
    assert jumped.startswith('the latest joint-state stamp, 1000000000 ns, had jumped ahead')
    # the plant restarted: the clock went back from 5 s to 0.01 s
    restarted = resync_reason(5 * S, 5 * S, H, H)
    assert restarted == "the joint states' stamps went back from 5000000000 ns to 10000000 ns"
