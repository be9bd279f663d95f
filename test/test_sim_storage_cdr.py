"""gear_sim.storage.cdr: vectorised CDR decoding of the loop's numeric types equals rclpy's, per message."""
from __future__ import annotations

import numpy as np
import pytest

from gear_sim.storage.cdr import CdrError, decode_values, parse_one


def _ser(m):
    from rclpy.serialization import serialize_message
    return serialize_message(m)


def _array(data, label):
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    m = Float64MultiArray(data=list(data))
    if label is not None:
        m.layout.dim = [MultiArrayDimension(label=label, size=len(data), stride=len(data))]
    return m


def _pack(msgs: list[bytes]):
    buf = b"".join(msgs)
    ends = np.cumsum([len(m) for m in msgs])
    return buf, ends - [len(m) for m in msgs], ends


def test_arrays_of_mixed_layouts_decode_as_rclpy_does():
    """Same-length messages that differ outside their values (another label of equal length) and
    messages of other lengths are each decoded right; the label is the first message's."""
    rng = np.random.default_rng(3)
    msgs, want = [], []
    for k in range(200):
        if k % 50 == 7:
            data, label = rng.normal(size=5), "a,b,c,d,e"  # as long as the usual label: same length
        elif k % 40 == 13:
            data, label = rng.normal(size=3), "p,q,r"
        else:
            data, label = rng.normal(size=5), "t,x1,x2"
        msgs.append(_ser(_array(data, label)))
        want.append(data)
    buf, start, end = _pack(msgs)
    v = decode_values("std_msgs/msg/Float64MultiArray", buf, start, end)
    assert v.label == "t,x1,x2" and v.values.shape == (200, 5)
    for row, w in zip(v.values, want):
        np.testing.assert_array_equal(row[:len(w)], w)
        assert np.isnan(row[len(w):]).all()


def test_float64_and_clock():
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64
    xs = [0.0, -1.5, 1e300, np.pi]
    buf, s, e = _pack([_ser(Float64(data=x)) for x in xs])
    np.testing.assert_array_equal(decode_values("std_msgs/msg/Float64", buf, s, e).values[:, 0], xs)
    clocks = []
    for sec, ns in [(0, 0), (12, 999_999_999), (1_700_000_000, 5)]:
        c = Clock()
        c.clock.sec, c.clock.nanosec = sec, ns
        clocks.append(_ser(c))
    buf, s, e = _pack(clocks)
    got = decode_values("rosgraph_msgs/msg/Clock", buf, s, e).values[:, 0]
    np.testing.assert_array_equal(got, [0.0, 12 + 999_999_999e-9, 1_700_000_000 + 5e-9])


def test_big_endian_cdr_is_decoded():
    """A CDR_BE message (as another DDS vendor may write it, here by rosbags' serializer)."""
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    M = ts.types["std_msgs/msg/Float64MultiArray"]
    L = ts.types["std_msgs/msg/MultiArrayLayout"]
    D = ts.types["std_msgs/msg/MultiArrayDimension"]
    msg = M(layout=L(dim=[D(label="t,x", size=2, stride=2)], data_offset=0), data=np.array([1.25, -7.0]))
    be = bytes(ts.serialize_cdr(msg, M.__msgtype__, little_endian=False))
    le = bytes(ts.serialize_cdr(msg, M.__msgtype__, little_endian=True))
    assert be[1] == 0 and le[1] == 1
    for data in (be, le):
        p = parse_one("std_msgs/msg/Float64MultiArray", data)
        assert p.label == "t,x"
        np.testing.assert_array_equal(p.values, [1.25, -7.0])
    buf, s, e = _pack([be, be])
    np.testing.assert_array_equal(decode_values("std_msgs/msg/Float64MultiArray", buf, s, e).values,
                                  [[1.25, -7.0], [1.25, -7.0]])


@pytest.mark.parametrize("data, match", [
    (b"\x00\x01", "shorter than the 4-byte CDR header"),
    (b"\x00\x07\x00\x00" + bytes(8), "not plain CDR"),
    (b"\x00\x01\x00\x00" + (1).to_bytes(4, "little") + (200).to_bytes(4, "little") + b"ab", "string of length 200"),
    (b"\x00\x01\x00\x00" + bytes(4) + bytes(4) + (9).to_bytes(4, "little") + bytes(16), "9 doubles from byte"),
])
def test_garbage_is_refused_naming_the_byte(data, match):
    with pytest.raises(CdrError, match=match):
        parse_one("std_msgs/msg/Float64MultiArray", data)
    buf, s, e = _pack([data])
    with pytest.raises(CdrError, match=match):
        decode_values("std_msgs/msg/Float64MultiArray", buf, s, e)


def test_a_type_that_is_not_numeric_is_refused():
    with pytest.raises(CdrError, match="not one of the numeric loop types"):
        decode_values("std_msgs/msg/String", b"", np.zeros(1, int), np.zeros(1, int))
