"""Sequence numbers and the device clock, tracked once across the connections of a source."""

from __future__ import annotations

from poseaug_stream.stream.protocol import DecoderStats, SequenceTracker, StreamDecoder
from poseaug_stream.stream.protocol.synthetic import synthetic_imu


def test_gaps_are_counted_across_reconnects_and_wraps():
    tr, st = SequenceTracker(), DecoderStats()
    t = [tr.step(s, s * 1000, st) for s in range(65530, 65536)]
    tr.new_link()  # link lost, 10 frames missed, the device kept numbering (and wrapped)
    t += [tr.step(s, (65536 + s) * 1000, st) for s in range(10, 20)]
    assert (st.dropped_frames, st.seq_gaps, st.seq_wraps) == (10, 1, 1)
    assert all(b > a for a, b in zip(t, t[1:]))
    assert tr.step(19, 0, st) is None and st.duplicates == 1


def test_a_rebooted_device_restarts_the_count_and_time_stays_monotonic():
    tr, st = SequenceTracker(), DecoderStats()
    times = [tr.step(s, 5_000_000 + s * 16_667, st) for s in range(100, 200)]
    tr.new_link()
    times += [tr.step(s, s * 16_667, st) for s in range(0, 50)]  # seq and clock from 0
    assert (st.device_restarts, st.dropped_frames, st.out_of_order) == (1, 0, 0)
    assert all(b > a for a, b in zip(times, times[1:]))
    assert times[100] == times[99] + 1 and times[101] - times[100] == 16_667


def test_a_clock_going_back_on_the_same_link_is_reordering_not_a_restart():
    tr, st = SequenceTracker(), DecoderStats()
    for s in range(100, 200):
        tr.step(s, 5_000_000 + s * 16_667, st)
    tr.step(0, 0, st)
    assert (st.device_restarts, st.out_of_order) == (0, 1)


def test_an_outage_longer_than_half_the_seq_range_is_sized_from_the_clock():
    """At 600 frames/s a 2-min outage is 72000 frames: more than the u16 seq can tell apart
    from reordering; on a new connection with the clock moving on, the clock sizes it."""
    tr, st = SequenceTracker(rate_hz=600.0), DecoderStats()
    period = 1e6 / 600
    for s in range(100):
        tr.step(s, int(s * period), st)
    tr.new_link()
    lost = 72_000
    s0 = 100 + lost
    for s in range(s0, s0 + 10):
        tr.step(s & 0xFFFF, int(s * period) & 0xFFFFFFFF, st)
    assert (st.dropped_frames, st.long_gaps, st.device_restarts, st.out_of_order) == (lost, 1, 0, 0)


def test_the_decoder_keeps_its_tracker_over_reset():
    """A source resets its decoder on every reconnect: frames lost meanwhile are drops, and the
    decoder's ``time_us`` is the one the pipeline uses (no second tracker)."""
    wire = synthetic_imu(30, n_sensors=1).wire_frames()
    dec = StreamDecoder()
    out = dec.feed(b"".join(wire[:10]) + wire[10][:7])
    dec.reset()  # the link went down mid-frame
    out += dec.feed(b"".join(wire[20:]))
    assert [f.seq for f in out] == list(range(10)) + list(range(20, 30))
    assert (dec.stats.dropped_frames, dec.stats.seq_gaps, dec.pending_bytes) == (10, 1, 0)
    ref = StreamDecoder().feed(b"".join(wire))
    assert [f.time_us for f in out] == [f.time_us for f in ref[:10] + ref[20:]]
