"""Reading a recorded bag back with readers independent of our own bag code."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader


def topic_counts_rosbags(bag: Path) -> dict[str, tuple[str, int]]:
    """topic -> (type, message count), as rosbags' AnyReader lists the bag."""
    with AnyReader([bag]) as reader:
        counts: dict[str, list] = {}
        for conn in reader.connections:
            entry = counts.setdefault(conn.topic, [conn.msgtype, 0])
            entry[1] += conn.msgcount
        return {topic: (t, n) for topic, (t, n) in counts.items()}


def decoded(bag: Path, topic: str) -> list:
    """Every message on ``topic`` decoded from the embedded schemas (mcap_ros2), in log order."""
    mcap_files = sorted(bag.glob('*.mcap'))
    assert mcap_files, f'no .mcap file in {bag}'
    out = []
    with open(mcap_files[0], 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, msg in reader.iter_decoded_messages(topics=[topic]):
            out.append(msg)
    return out


def by_topic(bag: Path) -> dict[str, list]:
    """topic -> decoded messages for every topic in the bag."""
    result = defaultdict(list)
    with open(sorted(bag.glob('*.mcap'))[0], 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, msg in reader.iter_decoded_messages():
            result[channel.topic].append(msg)
    return dict(result)
