"""From a bag's schema to a function CDR bytes -> message object (no rclpy needed).

The fastest correct decoder at hand: rclpy's C deserializer when the type is installed and
its definition is the one in the bag (same schema text) and its C type support loads, else
mcap_ros2's decoder built from the bag's own schema (a service event stored as ``.srv`` text
is first turned into its event message, ``schema.service_event_schema``).
"""

from __future__ import annotations

import importlib
import re
from typing import Any, Callable

from mcap.records import Schema as McapSchema

from snake_msgs_py.bag import schema as schema_mod
from snake_msgs_py.errors import BagError

Decoder = Callable[[bytes], Any]


class TypeSupportUnavailable(BagError):
    """The type is installed with the bag's definition, but rclpy cannot load its C support."""


def message_class(type_name: str) -> Any:
    """The Python message class of 'pkg/msg/Type'; BagError if it is not installed."""
    package, namespace, name = schema_mod.split_type(type_name)
    try:
        return getattr(importlib.import_module(f'{package}.{namespace}'), name)
    except (ImportError, AttributeError) as err:
        raise BagError(f'message type {type_name!r} is not installed ({err})') from err


def installed_decoder(schema: schema_mod.Schema) -> Decoder | None:
    """rclpy's deserializer for a schema whose type is installed with the same definition.

    TypeSupportUnavailable when rclpy cannot load the type's C support (e.g. a process that
    inherited another ROS venv's library path): the caller decodes from the schema instead.
    """
    try:
        from rclpy.serialization import deserialize_message
        cls = message_class(schema.name)
        if schema_mod.full_text(schema.name).text != schema.text:
            return None  # another version of the type: only the bag's own schema is right
    except (ImportError, AttributeError, BagError, OSError):
        return None
    try:
        from rclpy.exceptions import NoTypeSupportImportedException
        from rclpy.type_support import check_for_type_support
        from rosidl_generator_py.import_type_support_impl import UnsupportedTypeSupport
    except ImportError:
        return None
    try:
        # Loaded now, not at the first message: a failure there would end the whole pass.
        check_for_type_support(cls)
    except (UnsupportedTypeSupport, NoTypeSupportImportedException, ImportError,
            AttributeError, OSError) as err:
        raise TypeSupportUnavailable(
            f'rclpy cannot load the type support of {schema.name} ({type(err).__name__}:'
            f' {str(err)[:120]})') from err
    return lambda data: deserialize_message(data, cls)


def parseable_schema(schema: schema_mod.Schema) -> schema_mod.Schema:
    """The schema with underscores dropped from its type names (service events: Name_Event).

    mcap_ros2's parser refuses message names outside ``[A-Z][A-Za-z0-9]*``, which rosbag2's
    service-event types (``pkg/srv/Name_Event``, ``Name_Request``) are; names do not enter
    the CDR bytes, so renaming them consistently changes nothing in what is decoded.
    """
    parts = schema_mod.split_full_text(schema.text)
    names = [schema.name] + [part.name for part in parts[1:]]
    taken = {n.rsplit('/', 1)[-1] for n in names}
    renames = {}
    for name in names:
        base = name.rsplit('/', 1)[-1]
        if '_' in base and base not in renames:
            new = base.replace('_', '')
            while new in taken:
                new += 'X'
            taken.add(new)
            renames[base] = new
    if not renames:
        return schema
    pattern = re.compile(r'(?m)^(\s*(?:[A-Za-z0-9_]+/)?)(' + '|'.join(
        re.escape(b) for b in sorted(renames, key=len, reverse=True)) + r')(?=[\[\s<])')

    def fix_text(text: str) -> str:
        return pattern.sub(lambda m: m.group(1) + renames[m.group(2)], text)

    def fix_name(name: str) -> str:
        head, _, base = name.rpartition('/')
        return f'{head}/{renames.get(base, base)}' if head else renames.get(base, base)

    pieces = [fix_text(parts[0].text)]
    pieces += [f'MSG: {fix_name(part.name)}\n{fix_text(part.text)}' for part in parts[1:]]
    return schema_mod.Schema(fix_name(schema.name), schema.encoding,
                             ('\n' + schema_mod.DELIMITER).join(pieces))


def schema_decoder(topic: str, type_name: str, schema: schema_mod.Schema | None,
                   schema_id: int = 0,
                   notes: dict[str, str] | None = None) -> tuple[Decoder, str]:
    """(decoder, 'rclpy' or 'mcap_ros2') for a topic's schema; BagError saying why if none.

    ``notes`` gets topic -> why rclpy was not used, when its type support failed to load.
    """
    if schema is None:
        raise BagError(f'{topic}: the bag holds no schema for {type_name or "its type"}')
    if schema.encoding != 'ros2msg':
        raise BagError(f'{topic}: schema encoding {schema.encoding!r}; only ros2msg'
                       ' schemas are decoded')
    try:
        decoder = installed_decoder(schema)
    except TypeSupportUnavailable as err:
        decoder = None
        if notes is not None:
            notes[topic] = str(err)
    if decoder is not None:
        return decoder, 'rclpy'
    from mcap_ros2.decoder import DecoderFactory

    try:
        usable = parseable_schema(schema_mod.service_event_schema(schema))
        record = McapSchema(id=schema_id, name=usable.name, encoding=usable.encoding,
                            data=usable.data)
        decoder = DecoderFactory().decoder_for('cdr', record)
    except Exception as err:  # mcap_ros2's schema parser raises bare Exceptions
        raise BagError(f'{topic}: its {type_name} schema does not parse'
                       f' ({type(err).__name__}: {str(err)[:120]})') from err
    if decoder is None:
        raise BagError(f'{topic}: no decoder for its {schema.encoding} schema')
    return decoder, 'mcap_ros2'
