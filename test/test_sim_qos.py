"""gear_sim.qos: the offered-QoS YAML as rosbag2 writes and reads it, and the QoS adaptation
for recording and replay (rosbags reads our text too)."""
from __future__ import annotations

import pytest

from gear_sim.qos import QosRecord, offer_for_replay, parse_offered_qos, request_for_offers, to_yaml

from recording_files import GRAPH_QOS, ROSBAG2_QOS_TEXT


def test_qos_yaml_is_rosbag2_text():
    assert to_yaml([GRAPH_QOS]) == ROSBAG2_QOS_TEXT
    assert to_yaml([]) == "[]"
    two = to_yaml([GRAPH_QOS, GRAPH_QOS])
    assert two == ROSBAG2_QOS_TEXT + "\n" + ROSBAG2_QOS_TEXT


def test_qos_parse_round_trip_and_version8_integers():
    assert parse_offered_qos(ROSBAG2_QOS_TEXT) == [GRAPH_QOS]
    v8 = ROSBAG2_QOS_TEXT.replace("history: unknown", "history: 3").replace("reliability: reliable", "reliability: 1") \
        .replace("durability: volatile", "durability: 2").replace("liveliness: automatic", "liveliness: 1")
    assert parse_offered_qos(v8) == [GRAPH_QOS]
    assert parse_offered_qos("[]") == []
    with pytest.raises(ValueError, match="lacks"):
        parse_offered_qos("- history: unknown\n  depth: 0")


def test_qos_adaptation_as_rosbag2():
    best = QosRecord(reliability="best_effort")
    assert request_for_offers([GRAPH_QOS], 500).reliability == "reliable"
    assert request_for_offers([GRAPH_QOS], 500).depth == 500
    assert request_for_offers([GRAPH_QOS, best], 10).reliability == "best_effort"
    tl = QosRecord(durability="transient_local")
    assert request_for_offers([tl, tl], 10).durability == "transient_local"
    assert request_for_offers([tl, GRAPH_QOS], 10).durability == "volatile"
    replay = offer_for_replay([GRAPH_QOS, GRAPH_QOS])
    assert (replay.history, replay.depth, replay.reliability) == ("keep_last", 10, "reliable")
    assert offer_for_replay([GRAPH_QOS, best]) == QosRecord()


def test_rosbags_reads_our_qos_text():
    from rosbags.rosbag2.metadata import parse_qos

    (q,) = parse_qos(ROSBAG2_QOS_TEXT)
    assert q.reliability.name == "RELIABLE" and q.durability.name == "VOLATILE"
    assert q.deadline.sec == 9223372036 and q.deadline.nsec == 854775807
