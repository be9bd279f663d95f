"""Not a test module any more: the old name of the recording helpers, kept for the files that
still import them from here (test_recording_ros.py, test_replay_ros.py). The helpers live in
recording_files.py; the tests of test_recording_format.py are in test_sim_recording_schemas.py,
_qos.py, _writer.py and _reader.py. Delete this file once nothing imports it."""
from recording_files import GRAPH_QOS, ROSBAG2_QOS_TEXT, _samples, _serialize, check_file_crcs, write_session

__all__ = ["GRAPH_QOS", "ROSBAG2_QOS_TEXT", "_samples", "_serialize", "check_file_crcs", "write_session"]
