"""Pre-serialized messages (gear_sim.ros.messages.Packed): the same bytes as rclpy's serialization."""
from __future__ import annotations

import array

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock as ClockMsg  # noqa: E402
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension  # noqa: E402

from gear_sim import contract as C  # noqa: E402
from gear_sim.ros.messages import (labelled_array, packed_array, packed_clock, packed_float64,  # noqa: E402
                                   packed_rows, time_msg)

VALUES = [0.0, -0.0, 1.2, -3.5e-300, 1e300, float("inf"), 0.1 + 0.2, 123456.789]


@pytest.mark.parametrize("topic", [C.PLANT_STATE, C.APPLIED_INPUT, C.OBSERVER_STATE])
def test_packed_array_equals_rclpys_serialization(topic):
    n = len(topic.labels)
    pack = packed_array(topic.label, n)
    rng = np.random.default_rng(n)
    for row in [VALUES[:n], *(rng.standard_normal(n) * 10.0 ** rng.integers(-8, 8) for _ in range(50))]:
        msg = labelled_array(topic.label, n)
        msg.data = array.array("d", [float(x) for x in row])
        assert pack(*[float(x) for x in row]) == bytes(serialize_message(msg))


def test_packed_float64_and_clock_equal_rclpys_serialization():
    pack_y, pack_clock = packed_float64(), packed_clock()
    for v in VALUES + [float(x) for x in np.random.default_rng(1).standard_normal(50)]:
        assert pack_y(v) == bytes(serialize_message(Float64(data=v)))
    for t in (0.0, 0.01, 0.99999999999, 1.5, 79.99, 1234.5678901, 2.0 ** 30):
        assert pack_clock(t) == bytes(serialize_message(ClockMsg(clock=time_msg(t))))


def test_the_row_reader_reads_back_rclpys_bytes_of_every_loop_row_and_refuses_others():
    from gear_sim.loop.rows import RowReader

    read_y = RowReader(C.DISPLACEMENT.type, 1)
    for v in VALUES[:5] + [float(x) for x in np.random.default_rng(2).standard_normal(20)]:
        assert read_y(bytes(serialize_message(Float64(data=v)))) == (v,)
    for topic in (C.PLANT_STATE, C.APPLIED_INPUT, C.OBSERVER_STATE):
        n = len(topic.labels)
        read = RowReader(topic.type, n)
        for row in (VALUES[:n], [float(i) * 0.5 for i in range(n)]):
            msg = labelled_array(topic.label, n)
            msg.data = array.array("d", row)
            assert read(bytes(serialize_message(msg))) == tuple(row)
        short = labelled_array(topic.label, n - 1)
        short.data = array.array("d", [1.0] * (n - 1))
        assert read(bytes(serialize_message(short))) is None  # fewer values than a row has
    assert RowReader(C.APPLIED_INPUT.type, 2)(b"\x00\x01\x00\x00\x05") is None  # not CDR of the type
    with pytest.raises(ValueError, match="count must be >= 1"):
        RowReader(C.DISPLACEMENT.type, 0)


def test_blocks_of_applied_input_rows_are_rclpys_bytes_and_are_read_back_whole_at_every_size():
    """The plant's confirmations go out as blocks of rows (two dimensions), its news as one row."""
    from gear_sim.loop.rows import RowReader

    width = len(C.APPLIED_INPUT.labels)
    read = RowReader(C.APPLIED_INPUT.type, None)
    rng = np.random.default_rng(3)
    for rows in (1, 8, 3, 1, 9, 8, 2, 5, 4, 6, 7, 10, 8):  # more sizes than the reader keeps layouts of
        values = [float(x) for x in rng.standard_normal(rows * width)]
        msg = Float64MultiArray()
        if rows == 1:
            msg = labelled_array(C.APPLIED_INPUT.label, width)
        else:
            msg.layout.dim = [MultiArrayDimension(label="samples", size=rows, stride=rows * width),
                              MultiArrayDimension(label=C.APPLIED_INPUT.label, size=width, stride=width)]
        msg.data = array.array("d", values)
        raw = packed_rows(C.APPLIED_INPUT.label, width, rows)(*values)
        assert raw == bytes(serialize_message(msg)), rows
        assert read(raw) == tuple(values), rows
    assert read(b"\x00\x01\x00\x00\x05") is None
