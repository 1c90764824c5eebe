"""Message schemas for MCAP bags from the `.msg` files, as rosbag2 Jazzy builds them; no rclpy.

rosbag2's ``LocalMessageDefinitionSource`` (docs/design.md#schema-rule) stores, for a type, its ``.msg`` text
followed by each dependency once, depth-first, dependencies of each type visited in sorted
order; each dependency is preceded by a newline, a line of 80 ``=`` and ``MSG: <name>``,
where the name is spelled as in the field (a bare ``Foo`` in package ``p`` becomes ``p/Foo``).
When a type has no ``.msg`` file the same is done with ``.idl`` files (encoding ``ros2idl``).
A service event type (``pkg/srv/Name_Event``) is stored as its ``.srv`` text (request, a line
``---``, response) and the dependencies of both halves; ``service_event_schema`` turns such a
schema into the event message it describes (``event_message_schema``).
The type hash (RIHS01) comes from the ``.json`` type description next to the ``.msg``.
"""

from __future__ import annotations

import json
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence

from snake_msgs_py.errors import BagError

DELIMITER = '=' * 80 + '\n'

# A field type at the start of a line: "pkg/Type" in "pkg/Type[] name" (same rule as rosbag2).
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_IDL_INCLUDE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)')
_ROS_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_2 = re.compile(rf'^({_ROS_NAME})/({_ROS_NAME})$')
_TYPE_3 = re.compile(rf'^({_ROS_NAME})/({_ROS_NAME})/({_ROS_NAME})$')
PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'})
# rosbag2 stops at this depth; a deeper chain is a cycle.
MAX_DEPTH = 50


@dataclass(frozen=True)
class Schema:
    """A bag schema: type name (pkg/msg/Type), encoding (ros2msg or ros2idl) and full text."""

    name: str
    encoding: str
    text: str

    @property
    def data(self) -> bytes:
        """The schema text as the bytes stored in the MCAP Schema record."""
        return self.text.encode('utf-8')


def split_type(type_name: str) -> tuple[str, str, str]:
    """'pkg/Type' or 'pkg/msg/Type' -> (pkg, 'msg', Type); BagError for anything else."""
    match = _TYPE_2.match(type_name)
    if match:
        return match.group(1), 'msg', match.group(2)
    match = _TYPE_3.match(type_name)
    if match:
        return match.group(1), match.group(2), match.group(3)
    raise BagError(f'invalid message type name {type_name!r}; expected pkg/Type or pkg/msg/Type')


def share_directory(package: str) -> Path:
    """The share/ directory of an installed ROS package (ament index, else sys.prefix/share)."""
    try:
        from ament_index_python.packages import (PackageNotFoundError,
                                                 get_package_share_directory)
    except ImportError:  # ament_index_python not installed: the fallback below still works
        pass
    else:
        if os.environ.get('AMENT_PREFIX_PATH'):
            try:
                return Path(get_package_share_directory(package))
            except (PackageNotFoundError, ValueError, LookupError):
                pass
    for prefix in dict.fromkeys((sys.prefix, sys.base_prefix)):
        candidate = Path(prefix) / 'share' / package
        if candidate.is_dir():
            return candidate
    raise BagError(
        f'package {package!r} not found: not in the ament index (AMENT_PREFIX_PATH='
        f'{os.environ.get("AMENT_PREFIX_PATH", "")!r}) nor under {sys.prefix}/share')


def definition_path(type_name: str, extension: str = '.msg') -> Path:
    """Path of the .msg (or .idl/.json) file of a type; BagError when the package is missing."""
    package, namespace, name = split_type(type_name)
    return share_directory(package) / namespace / f'{name}{extension}'


def msg_dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a .msg text, sorted, bare names prefixed with ``package/``."""
    deps = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        deps.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(deps)


def idl_dependencies(text: str) -> list[str]:
    """Types #include'd by an .idl text, sorted."""
    return sorted({m.group(1) for m in _IDL_INCLUDE.finditer(text)})


Loader = Callable[[str, str], 'str | None']


def file_loader(type_name: str, extension: str) -> str | None:
    """Text of a type's definition file from the installed share/ directories, None if absent."""
    path = definition_path(type_name, extension)
    try:
        return path.read_text(encoding='utf-8')
    except FileNotFoundError:
        return None
    except OSError as err:
        raise BagError(f'cannot read {path}: {err.strerror}') from err


def full_text(type_name: str, loader: Loader = file_loader) -> Schema:
    """The complete schema of ``type_name`` per docs/design.md#schema-rule (rosbag2's concatenation rule)."""
    root = normalise_type(type_name)
    service = service_of_event(root)
    if service is not None:
        text = loader(service, '.srv')
        if text is not None:
            return Schema(root, 'ros2msg', _concatenate(service, text, '.msg', 'MSG', loader))
    text = loader(type_name, '.msg')
    if text is not None:
        return Schema(root, 'ros2msg', _concatenate(type_name, text, '.msg', 'MSG', loader))
    text = loader(type_name, '.idl')
    if text is not None:
        body = _concatenate(type_name, text, '.idl', 'IDL', loader)
        return Schema(root, 'ros2idl', DELIMITER + f'IDL: {type_name}\n' + body)
    raise BagError(f'no .msg or .idl definition found for {type_name!r}')


def _concatenate(root: str, root_text: str, extension: str, tag: str, loader: Loader) -> str:
    seen: set[str] = set()

    def deps_of(type_name: str, text: str) -> list[str]:
        if extension == '.msg':
            return msg_dependencies(text, split_type(type_name)[0])
        return idl_dependencies(text)

    def append(type_name: str, text: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f'dependency chain deeper than {MAX_DEPTH} resolving {root!r}')
        parts = [text]
        for dep in deps_of(type_name, text):
            if dep in seen:
                continue
            seen.add(dep)
            dep_text = loader(dep, extension)
            if dep_text is None:
                raise BagError(f'{root!r} depends on {dep!r}, whose {extension} file is missing')
            parts.append('\n' + DELIMITER + f'{tag}: {dep}\n' + append(dep, dep_text, depth - 1))
        return ''.join(parts)

    return append(root, root_text, MAX_DEPTH)


def normalise_type(type_name: str) -> str:
    """'pkg/Type' -> 'pkg/msg/Type'; 'pkg/msg/Type' unchanged."""
    package, namespace, name = split_type(type_name)
    return f'{package}/{namespace}/{name}'


def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of an installed type, from its .json type description ('' if none)."""
    path = definition_path(type_name, '.json')
    try:
        description = json.loads(path.read_text(encoding='utf-8'))
    except FileNotFoundError:
        return ''
    except (OSError, ValueError) as err:
        raise BagError(f'cannot read the type description {path}: {err}') from err
    wanted = normalise_type(type_name)
    for entry in description.get('type_hashes', []):
        if entry.get('type_name') == wanted:
            return str(entry.get('hash_string', ''))
    return ''


# The event of a service call, as rosidl generates it for every service (pkg/srv/Name_Event):
# the call's info, and the request or the response (at most one of each).
EVENT_SUFFIX = '_Event'
SERVICE_SEPARATOR = '---'
EVENT_INFO_TYPE = 'service_msgs/ServiceEventInfo'
# service_msgs/msg/ServiceEventInfo (Jazzy), used when the package is not installed.
EVENT_INFO_TEXT = (
    'uint8 REQUEST_SENT = 0\nuint8 REQUEST_RECEIVED = 1\nuint8 RESPONSE_SENT = 2\n'
    'uint8 RESPONSE_RECEIVED = 3\nuint8 event_type\nbuiltin_interfaces/Time stamp\n'
    'char[16] client_gid\nint64 sequence_number\n')
TIME_TYPE = 'builtin_interfaces/Time'
TIME_TEXT = 'int32 sec\nuint32 nanosec\n'
_SEPARATOR_LINE = re.compile(r'(?m)^---[ \t]*\r?$')


def service_of_event(type_name: str) -> str | None:
    """'pkg/srv/Name_Event' -> 'pkg/srv/Name'; None for any other type."""
    try:
        package, namespace, name = split_type(type_name)
    except BagError:
        return None
    if namespace != 'srv' or not name.endswith(EVENT_SUFFIX) or name == EVENT_SUFFIX:
        return None
    return f'{package}/srv/{name[:-len(EVENT_SUFFIX)]}'


def _installed_or(type_name: str, fallback: str) -> str:
    try:
        text = file_loader(type_name, '.msg')
    except BagError:
        text = None
    return fallback if text is None else text


def service_event_schema(schema: Schema) -> Schema:
    """A service event's schema as its event message (``event_message_schema``) when it is
    stored as ``.srv`` text (request ``---`` response); any other schema unchanged."""
    if schema.encoding != 'ros2msg' or service_of_event(schema.name) is None:
        return schema
    parts = split_full_text(schema.text)
    halves = _SEPARATOR_LINE.split(parts[0].text)
    if len(halves) != 2:
        return schema  # already the event message (or not a .srv text: left to the parser)
    return event_message_schema(schema.name, halves[0], halves[1], parts[1:])


def event_message_schema(type_name: str, request: str, response: str,
                         deps: Sequence[SchemaPart] = ()) -> Schema:
    """The ros2msg schema of service event ``type_name`` from its request and response texts.

    Its root is ``service_msgs/ServiceEventInfo info``, ``<Name>_Request[<=1] request`` and
    ``<Name>_Response[<=1] response``; the halves become ``MSG: pkg/<Name>_Request`` and
    ``_Response`` definitions, followed by ``deps`` and ServiceEventInfo (with Time) if absent.
    """
    service = service_of_event(type_name)
    if service is None:
        raise BagError(f'{type_name!r} is not a service event type (pkg/srv/Name_Event)')
    package, _, name = split_type(service)
    root = (f'{EVENT_INFO_TYPE} info\n{name}_Request[<=1] request\n'
            f'{name}_Response[<=1] response\n')
    pieces = [root, f'MSG: {package}/{name}_Request\n{request}',
              f'MSG: {package}/{name}_Response\n{response}']
    have = {part.name for part in deps}
    pieces += [f'MSG: {part.name}\n{part.text}' for part in deps]
    if not have & {EVENT_INFO_TYPE, 'service_msgs/msg/ServiceEventInfo'}:
        pieces.append(f'MSG: {EVENT_INFO_TYPE}\n{_installed_or(EVENT_INFO_TYPE, EVENT_INFO_TEXT)}')
    if not have & {TIME_TYPE, 'builtin_interfaces/msg/Time'}:
        pieces.append(f'MSG: {TIME_TYPE}\n{_installed_or(TIME_TYPE, TIME_TEXT)}')
    return Schema(normalise_type(type_name), 'ros2msg', ('\n' + DELIMITER).join(pieces))


@dataclass(frozen=True)
class SchemaPart:
    """One definition inside a ros2msg schema text: the type name after MSG: ('' for the root)."""

    name: str
    text: str


def split_full_text(text: str) -> list[SchemaPart]:
    """Split a ros2msg schema into its root and dependency definitions (inverse of full_text)."""
    pieces = text.split('\n' + DELIMITER)
    parts = [SchemaPart('', pieces[0])]
    for piece in pieces[1:]:
        header, _, body = piece.partition('\n')
        if not header.startswith('MSG: '):
            raise BagError(f'schema part does not start with "MSG: ": {header[:60]!r}')
        parts.append(SchemaPart(header[len('MSG: '):], body))
    return parts


def schemas_for(type_names: Iterable[str], loader: Loader = file_loader) -> dict[str, Schema]:
    """Schemas of several types, keyed by pkg/msg/Type."""
    return {normalise_type(t): full_text(t, loader) for t in type_names}


def dict_loader(texts: dict[str, str]) -> Loader:
    """A loader over an in-memory {type name: .msg text} map (for schemas parsed from a bag)."""
    def load(type_name: str, extension: str) -> str | None:
        if extension != '.msg':
            return None
        for key in (type_name, normalise_type(type_name)):
            if key in texts:
                return texts[key]
        package, _, name = split_type(type_name)
        return texts.get(f'{package}/{name}')
    return load


__all__: Sequence[str] = (
    'DELIMITER', 'Schema', 'SchemaPart', 'full_text', 'msg_dependencies', 'idl_dependencies',
    'split_full_text', 'type_hash', 'share_directory', 'definition_path', 'normalise_type',
    'split_type', 'schemas_for', 'dict_loader', 'file_loader')
