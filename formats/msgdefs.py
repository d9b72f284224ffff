"""Message definitions carried by a bag, and the decoders built from them.

Where the definitions come from (each reader fills a :class:`MessageDefinition` per topic):

- ROS 1 bags: the connection header's ``message_definition`` (the concatenated ``.msg``
  format: the type's own fields, then ``====...`` / ``MSG: pkg/Type`` sections for every
  nested type) and ``md5sum``.
- MCAP (bare files and rosbag2 mcap storage): the channel's schema, encoding ``ros2msg``
  (the same concatenated format), ``ros2idl`` (``====...`` / ``IDL: pkg/msg/Type``
  sections) or ``ros1msg``.
- rosbag2 sqlite3 storage: the ``message_definitions`` table of newer bags (Iron and later:
  ``encoding``, ``encoded_message_definition``, ``type_description_hash``); ``metadata.yaml``
  (version 7 and later) gives the ``type_description_hash`` (RIHS01) of every topic.

A message is decoded with the bag's own definition (one typestore per type and definition,
built on first use and kept for the whole read: :class:`Decoders`). When that definition
is the standard one (the same ROS 1 md5 or ROS 2 RIHS01 hash, computed from the parsed
fields, as the fixed store's type), the fixed store of :func:`typestore` is
used: :func:`standard_decoder` is the seam where faster decoders of standard types plug in.
The fixed store is also the fallback for a type the bag carries no definition of (older
sqlite3 bags); when the bag's hash of such a type differs from the standard one, a warning
says the standard definition was used regardless. A bag definition that does not parse, or
does not fit the message bytes while the standard one does (rosbag2's own test bags carry
placeholder definitions such as ``uint8 level`` for ``rcl_interfaces/Log``), gives way to
the standard definition with one warning naming the topic.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from formats.errors import LogFormatError, UnknownColumnWarning
from formats.topic_map import normalize_type

if TYPE_CHECKING:
    from pathlib import Path

__all__ = [
    "NO_DEFINITION",
    "Decoder",
    "Decoders",
    "MessageDefinition",
    "definition_types",
    "from_schema",
    "is_service_event",
    "standard_decoder",
    "typestore",
]

Decoder = Callable[[bytes], Any]
"""Serialized message bytes (ROS 1 or CDR) -> decoded message."""

NO_DEFINITION = ""
"""The ``encoding`` of a :class:`MessageDefinition` when the bag carries no text."""

_SEPARATOR = "=" * 80 + "\n"


@dataclass(frozen=True)
class MessageDefinition:
    """A message type as a bag defines it.

    Attributes:
        msgtype: Type name, ``pkg/msg/Type``.
        encoding: ``ros1msg``, ``ros2msg``, ``ros2idl``, or :data:`NO_DEFINITION`.
        text: The definition text (empty without one).
        digest: The bag's hash of the type: ROS 1 ``md5sum`` or ROS 2
            ``type_description_hash`` (``RIHS01_...``); empty when not given.
    """

    msgtype: str
    encoding: str = NO_DEFINITION
    text: str = ""
    digest: str = ""


def from_schema(name: str, encoding: str, text: str) -> MessageDefinition:
    """The definition an MCAP schema carries (none unless ros2msg, ros2idl or ros1msg)."""
    known = encoding in {"ros1msg", "ros2msg", "ros2idl"} and bool(text)
    return MessageDefinition(
        normalize_type(name), encoding if known else NO_DEFINITION, text if known else ""
    )


def is_service_event(topic: str, msgtype: str) -> bool:
    """Whether a topic carries rosbag2's recorded service events (never decoded here)."""
    return topic.endswith("/_service_event") or ("/srv/" in msgtype and msgtype.endswith("_Event"))


def definition_types(definition: MessageDefinition) -> dict[str, Any]:
    """The types (rosbags ``Typesdict``) a definition text declares.

    Raises:
        LogFormatError: An unknown encoding, or a text that does not parse.
    """
    from rosbags.typesys import TypesysError, get_types_from_idl, get_types_from_msg  # noqa: PLC0415

    text, name = definition.text, definition.msgtype
    try:
        if definition.encoding in {"ros1msg", "ros2msg"}:
            return dict(get_types_from_msg(text, name))
        if definition.encoding == "ros2idl":
            types: dict[str, Any] = {}
            if text.startswith(_SEPARATOR + "IDL: "):
                for section in text.split(_SEPARATOR)[1:]:
                    _, _, idl = section.partition("\n")
                    types.update(get_types_from_idl(idl))
            else:
                types.update(get_types_from_idl(text))
            return types
    except (TypesysError, ValueError, KeyError, IndexError) as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise LogFormatError(
            f"the {definition.encoding} definition of {name} does not parse ({first})"
        ) from err
    raise LogFormatError(f"unsupported message definition encoding {definition.encoding!r}")


@functools.cache
def typestore(ros: int) -> Any:
    """Rosbags' ROS 1 (Noetic) or ROS 2 (Humble) typestore, built once per process.

    A new typestore compiles its (de)serializers again on first use of each type, which
    costs more than reading a small log; the store is never modified, so one is shared.
    """
    from rosbags.typesys import Stores, get_typestore  # noqa: PLC0415

    return get_typestore(Stores.ROS1_NOETIC if ros == 1 else Stores.ROS2_HUMBLE)


def _digest(store: Any, msgtype: str, ros: int) -> str:
    """ROS 1 md5 or ROS 2 RIHS01 hash of ``msgtype`` in ``store`` (from its parsed fields)."""
    if ros == 1:
        return str(store.generate_msgdef(msgtype, ros_version=1)[1])
    return str(store.hash_rihs01(msgtype))


@functools.cache
def _standard_digest(msgtype: str, ros: int) -> str:
    """The standard store's hash of ``msgtype``; empty when the store lacks it."""
    store = typestore(ros)
    if msgtype not in store.fielddefs:
        return ""
    try:
        return _digest(store, msgtype, ros)
    except Exception:  # noqa: BLE001 - rosbags raises several types on odd definitions
        return ""


def standard_decoder(msgtype: str, ros: int) -> Decoder:
    """The decoder of a standard type (the fixed store's definition).

    This is the seam for faster decoders of standard types: it is only called when the
    bag's definition of ``msgtype`` is the standard one (or the bag carries none).
    """
    store = typestore(ros)
    if ros == 1:
        return lambda raw: store.deserialize_ros1(raw, msgtype)
    return lambda raw: store.deserialize_cdr(raw, msgtype)


def _comparable(digest: str, ros: int) -> bool:
    """Whether ``digest`` is a real type hash (test bags carry placeholders like ``hash1``)."""
    if ros == 1:
        return len(digest) == 32 and all(c in "0123456789abcdef" for c in digest)
    return digest.startswith("RIHS01_")


class _OwnDecoder:
    """Decodes with the bag's own definition, falling back to the standard one if only it fits.

    A stub definition (rosbag2's test bags carry ``uint8 level`` for ``rcl_interfaces/Log``)
    does not fit the bytes; when the standard definition does, it decodes that type from
    then on, with one warning. Only the first message can make that switch: once the bag's
    definition has decoded one, a message it cannot decode is damaged, not a reason to
    read the rest with another definition.
    """

    def __init__(self, where: str, store: Any, msgtype: str, ros: int, standard: str) -> None:
        self.where, self.store, self.msgtype, self.ros = where, store, msgtype, ros
        self.standard = standard
        self.fallback: Decoder | None = None
        self.proven = False  # the bag's definition decoded a message

    def __call__(self, raw: bytes) -> Any:
        if self.fallback is not None:
            return self.fallback(raw)
        try:
            if self.ros == 1:
                message = self.store.deserialize_ros1(raw, self.msgtype)
            else:
                message = self.store.deserialize_cdr(raw, self.msgtype)
        except Exception as err:
            if self.proven or not self.standard:
                raise
            fallback = standard_decoder(self.msgtype, self.ros)
            try:
                message = fallback(raw)
            except Exception:  # noqa: BLE001 - neither fits: the bag's error is the one to say
                raise err from None
            self.fallback = fallback
            warnings.warn(
                f"{self.where}: the bag's definition of {self.msgtype} does not fit its "
                f"messages ({err}); the standard definition does, and decodes them",
                UnknownColumnWarning,
                stacklevel=2,
            )
            return message
        self.proven = True
        return message


class Decoders:
    """One decoder per message type and definition of one bag, built on first use."""

    def __init__(self, path: Path, ros: int) -> None:
        """Decoders for bag ``path`` of ROS version ``ros`` (1: ROS 1 bags, 2: CDR)."""
        self.path, self.ros = path, ros
        self._cache: dict[MessageDefinition, Decoder] = {}
        self._standard: set[MessageDefinition] = set()
        self.own: set[str] = set()
        """Types decoded with the bag's own (non-standard) definition."""

    def decoder(self, topic: str, definition: MessageDefinition) -> Decoder:
        """The decoder of ``definition`` (cached), ``topic`` naming it in messages.

        Raises:
            LogFormatError: The bag carries no usable definition of a type the fixed store
                does not know either.
        """
        found = self._cache.get(definition)
        if found is None:
            found = self._cache[definition] = self._build(topic, definition)
            if not isinstance(found, _OwnDecoder):
                self._standard.add(definition)
        return found

    def is_standard(self, topic: str, definition: MessageDefinition) -> bool:
        """Whether messages of ``definition`` are decoded with the standard definition.

        True when the bag's definition is the standard one, when it carries none, or when
        its own does not parse (see :meth:`decoder`, which this builds first): the bytes
        then follow the fixed store's layout and may be read in bulk
        (:mod:`formats.layout`). False for a bag's own, different definition: its
        messages are decoded with it, by rosbags.

        Raises:
            LogFormatError: As :meth:`decoder`.
        """
        self.decoder(topic, definition)
        return definition in self._standard

    def _build(self, topic: str, definition: MessageDefinition) -> Decoder:
        msgtype = definition.msgtype
        standard = _standard_digest(msgtype, self.ros)
        if definition.encoding == NO_DEFINITION:
            if not standard:
                raise LogFormatError(
                    f"{self.path}: topic {topic}: unknown message type {msgtype} (the bag "
                    "carries no definition of it)"
                )
            if _comparable(definition.digest, self.ros) and definition.digest != standard:
                warnings.warn(
                    f"{self.path}: topic {topic}: the bag's hash of {msgtype} "
                    f"({definition.digest}) is not the standard one ({standard}) and the bag "
                    "carries no definition; decoded with the standard definition",
                    UnknownColumnWarning,
                    stacklevel=4,
                )
            return standard_decoder(msgtype, self.ros)
        try:
            store = self._store(definition)
            own = _digest(store, msgtype, self.ros)
        except LogFormatError as err:
            if not standard:
                raise LogFormatError(f"{self.path}: topic {topic}: {err}") from err
            warnings.warn(
                f"{self.path}: topic {topic}: {err}; decoded with the standard definition",
                UnknownColumnWarning,
                stacklevel=4,
            )
            return standard_decoder(msgtype, self.ros)
        if own == standard:
            return standard_decoder(msgtype, self.ros)
        self.own.add(msgtype)
        return _OwnDecoder(f"{self.path}: topic {topic}", store, msgtype, self.ros, standard)

    def _store(self, definition: MessageDefinition) -> Any:
        """A typestore holding exactly the types of ``definition``.

        Raises:
            LogFormatError: The definition does not parse or does not define its type.
        """
        from rosbags.typesys import Stores, get_typestore  # noqa: PLC0415

        types = definition_types(definition)
        if definition.msgtype not in types:
            raise LogFormatError(
                f"the {definition.encoding} definition of {definition.msgtype} does not "
                "define that type"
            )
        store = get_typestore(Stores.EMPTY)
        try:
            store.register(types)
            _digest(store, definition.msgtype, self.ros)  # every nested type is defined
        except Exception as err:  # rosbags raises several types on an incomplete definition
            raise LogFormatError(
                f"the {definition.encoding} definition of {definition.msgtype} is unusable "
                f"({type(err).__name__}: {err})"
            ) from err
        return store
