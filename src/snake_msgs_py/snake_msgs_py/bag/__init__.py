"""rosbag2-compatible MCAP bags without rclpy: schemas, metadata, writer, reader (docs/design.md#bag-format)."""

from snake_msgs_py.bag.files import recover_command, recovered_path
from snake_msgs_py.bag.index import TopicSummary
from snake_msgs_py.bag.metadata import QosProfile, TopicRecord, parse_metadata
from snake_msgs_py.bag.reader import BagMessage, BagReader
from snake_msgs_py.bag.schema import Schema, full_text, type_hash
from snake_msgs_py.bag.writer import BagWriter, bag_file_name

__all__ = ['BagMessage', 'BagReader', 'BagWriter', 'QosProfile', 'Schema', 'TopicRecord',
           'TopicSummary', 'bag_file_name', 'full_text', 'parse_metadata', 'recover_command',
           'recovered_path', 'type_hash']
