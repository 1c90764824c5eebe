"""rosbag2 metadata: QoS profiles as rosbag2 Jazzy writes them, and metadata.yaml (no rclpy).

Version 9 (Jazzy) spells the QoS policies as strings and lists ``offered_qos_profiles`` as
a YAML sequence in metadata.yaml; the channel metadata of the MCAP file carries the same
list dumped to a YAML string. Older bags (versions 4-8) give the policies as integers of
the rmw enums and the list as a string; both are read here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import yaml

from snake_msgs_py.errors import BagError

METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'
NS_PER_S = 1_000_000_000


def duration_from_ns(ns: int) -> tuple[int, int]:
    """A duration in ns as rosbag2's (sec, nsec) pair."""
    return int(ns) // NS_PER_S, int(ns) % NS_PER_S

# rmw enum values (rmw/types.h), the integers of metadata versions < 9.
_HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
_RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                4: 'best_available'}
_DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
               4: 'best_available'}
_LIVELINESS = {0: 'system_default', 1: 'automatic', 2: 'manual_by_node', 3: 'manual_by_topic',
               4: 'unknown', 5: 'best_available'}
_POLICIES = {'history': _HISTORY, 'reliability': _RELIABILITY, 'durability': _DURABILITY,
             'liveliness': _LIVELINESS}


def policy_name(policy: str, value: int) -> str:
    """rosbag2's name for an rmw enum value of a QoS policy (history, reliability, ...)."""
    return _POLICIES[policy].get(int(value), 'unknown')


def _policy(name: str, value: Any) -> str:
    table = _POLICIES[name]
    if isinstance(value, bool):
        raise BagError(f'QoS {name} is {value!r}; expected a policy name or rmw enum integer')
    if isinstance(value, int):
        if value not in table:
            raise BagError(f'QoS {name} {value} is not an rmw enum value {sorted(table)}')
        return table[value]
    text = str(value).strip().lower()
    if text not in table.values():
        raise BagError(f'QoS {name} {value!r} is not one of {sorted(table.values())}')
    return text


def _duration(value: Any, what: str) -> tuple[int, int]:
    try:
        return int(value['sec']), int(value['nsec'])
    except (KeyError, TypeError, ValueError) as err:
        raise BagError(f'QoS {what} {value!r} is not a {{sec, nsec}} duration') from err


@dataclass(frozen=True)
class QosProfile:
    """One offered QoS profile as rosbag2 stores it; durations (sec, nsec), (0, 0) unspecified.

    Durations stay as the (sec, nsec) pair read, since old bags hold non-normalised values
    (Fast DDS's former "infinite" is sec 2147483647, nsec 4294967295).
    """

    history: str = 'keep_last'
    depth: int = 10
    reliability: str = 'reliable'
    durability: str = 'volatile'
    deadline: tuple[int, int] = (0, 0)
    lifespan: tuple[int, int] = (0, 0)
    liveliness: str = 'automatic'
    liveliness_lease_duration: tuple[int, int] = (0, 0)
    avoid_ros_namespace_conventions: bool = False

    def to_dict(self) -> dict[str, Any]:
        """The profile as rosbag2 Jazzy's YAML mapping (version 9 keys and order)."""
        def dur(value: tuple[int, int]) -> dict[str, int]:
            return {'sec': int(value[0]), 'nsec': int(value[1])}
        return {
            'history': self.history,
            'depth': int(self.depth),
            'reliability': self.reliability,
            'durability': self.durability,
            'deadline': dur(self.deadline),
            'lifespan': dur(self.lifespan),
            'liveliness': self.liveliness,
            'liveliness_lease_duration': dur(self.liveliness_lease_duration),
            'avoid_ros_namespace_conventions': bool(self.avoid_ros_namespace_conventions),
        }

    @classmethod
    def from_dict(cls, item: Mapping[str, Any]) -> 'QosProfile':
        """Parse one profile of any metadata version (integer or string policies)."""
        try:
            return cls(
                history=_policy('history', item['history']),
                depth=int(item['depth']),
                reliability=_policy('reliability', item['reliability']),
                durability=_policy('durability', item['durability']),
                deadline=_duration(item['deadline'], 'deadline'),
                lifespan=_duration(item['lifespan'], 'lifespan'),
                liveliness=_policy('liveliness', item['liveliness']),
                liveliness_lease_duration=_duration(
                    item['liveliness_lease_duration'], 'liveliness_lease_duration'),
                avoid_ros_namespace_conventions=bool(item['avoid_ros_namespace_conventions']),
            )
        except KeyError as err:
            raise BagError(f'QoS profile lacks the key {err.args[0]!r}: {dict(item)!r}') from err
        except (TypeError, ValueError) as err:
            raise BagError(f'invalid QoS profile {item!r}: {err}') from err


def qos_to_yaml(profiles: Sequence[QosProfile]) -> str:
    """The YAML text rosbag2 puts in the channel metadata ``offered_qos_profiles``."""
    if not profiles:
        return '[]'
    lines = []
    for profile in profiles:
        entry = profile.to_dict()
        first = True
        for key, value in entry.items():
            prefix = '- ' if first else '  '
            first = False
            if isinstance(value, dict):
                lines.append(f'{prefix}{key}:')
                lines.extend(f'    {k}: {v}' for k, v in value.items())
            elif isinstance(value, bool):
                lines.append(f'{prefix}{key}: {"true" if value else "false"}')
            else:
                lines.append(f'{prefix}{key}: {value}')
    return '\n'.join(lines)


def parse_qos(value: Any) -> list[QosProfile]:
    """Offered QoS profiles from a YAML string (metadata < 9, channel metadata) or a list (v9)."""
    if value in (None, ''):
        return []
    if isinstance(value, str):
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError as err:
            raise BagError(f'offered_qos_profiles is not valid YAML: {err}') from err
        if value is None:
            return []
    if not isinstance(value, list):
        raise BagError(f'offered_qos_profiles is {type(value).__name__}; expected a list')
    return [QosProfile.from_dict(item) for item in value]


@dataclass
class TopicRecord:
    """A topic of a bag: name, type (pkg/msg/Type), QoS offered, type hash, message count."""

    name: str
    type: str
    offered_qos_profiles: list[QosProfile] = field(default_factory=list)
    type_description_hash: str = ''
    serialization_format: str = 'cdr'
    message_count: int = 0


@dataclass
class BagInfo:
    """The content of a metadata.yaml (any version), normalised."""

    version: int
    storage_identifier: str
    relative_file_paths: list[str]
    starting_time_ns: int
    duration_ns: int
    message_count: int
    topics: list[TopicRecord]
    ros_distro: str = ''
    custom_data: dict[str, str] | None = None
    compression_format: str = ''
    compression_mode: str = ''
    files: list[dict[str, Any]] = field(default_factory=list)


def bag_information(
    file_name: str,
    topics: Sequence[TopicRecord],
    starting_time_ns: int,
    duration_ns: int,
    custom_data: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of metadata.yaml version 9 (one file)."""
    count = sum(t.message_count for t in topics)
    return {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': int(duration_ns)},
        'starting_time': {'nanoseconds_since_epoch': int(starting_time_ns)},
        'message_count': count,
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': t.name,
                    'type': t.type,
                    'serialization_format': t.serialization_format,
                    'offered_qos_profiles': [q.to_dict() for q in t.offered_qos_profiles],
                    'type_description_hash': t.type_description_hash,
                },
                'message_count': t.message_count,
            }
            for t in topics
        ],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{
            'path': file_name,
            'starting_time': {'nanoseconds_since_epoch': int(starting_time_ns)},
            'duration': {'nanoseconds': int(duration_ns)},
            'message_count': count,
        }],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ROS_DISTRO,
    }


def dump_yaml(data: Any) -> str:
    """YAML text in block style, keys in insertion order (as rosbag2 lays metadata out)."""
    text: str = yaml.safe_dump(data, sort_keys=False, default_flow_style=False,
                               allow_unicode=True, width=1_000_000)
    return text


def metadata_yaml(information: Mapping[str, Any]) -> str:
    """The whole metadata.yaml text for a ``rosbag2_bagfile_information`` mapping."""
    return dump_yaml({'rosbag2_bagfile_information': dict(information)})


def parse_metadata(text: str, source: str = 'metadata.yaml') -> BagInfo:
    """Parse a metadata.yaml of any version (4..9); BagError naming the missing key."""
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise BagError(f'{source}: not valid YAML ({err})') from err
    if not isinstance(document, dict):
        raise BagError(f'{source}: expected a mapping, got {type(document).__name__}')
    info = document.get('rosbag2_bagfile_information', document)
    try:
        version = int(info['version'])
        topics = []
        for entry in info.get('topics_with_message_count') or []:
            meta = entry['topic_metadata']
            topics.append(TopicRecord(
                name=str(meta['name']),
                type=str(meta['type']),
                offered_qos_profiles=parse_qos(meta.get('offered_qos_profiles')),
                type_description_hash=str(meta.get('type_description_hash') or ''),
                serialization_format=str(meta.get('serialization_format', 'cdr')),
                message_count=int(entry.get('message_count', 0)),
            ))
        return BagInfo(
            version=version,
            storage_identifier=str(info['storage_identifier']),
            relative_file_paths=[str(p) for p in info.get('relative_file_paths') or []],
            starting_time_ns=int(info['starting_time']['nanoseconds_since_epoch']),
            duration_ns=int(info['duration']['nanoseconds']),
            message_count=int(info['message_count']),
            topics=topics,
            ros_distro=str(info.get('ros_distro') or ''),
            custom_data=info.get('custom_data'),
            compression_format=str(info.get('compression_format') or ''),
            compression_mode=str(info.get('compression_mode') or ''),
            files=list(info.get('files') or []),
        )
    except KeyError as err:
        raise BagError(f'{source}: the metadata key {err.args[0]!r} is missing') from err
    except (TypeError, ValueError) as err:
        raise BagError(f'{source}: invalid metadata ({err})') from err
