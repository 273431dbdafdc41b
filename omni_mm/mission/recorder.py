# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Write a standard ROS 2 MCAP file: CDR messages as received, ``ros2msg`` schemas; read one back.

The file has the ``ros2`` profile, one ``ros2msg`` schema per message type (the ``.msg`` text
of the type followed by every type it uses, separated as rosbag2 does) and one ``cdr`` channel
per topic, so Foxglove, ``ros2 bag`` (with the mcap plugin) and :mod:`mcap_ros2` read it.
The ROS side (raw subscriptions) lives in :mod:`omni_mm.nodes.mission_monitor`; this module
only formats, so it needs no ROS import: message definitions are read from the ``share/<pkg>/msg``
folders of the prefixes it is given. :func:`recorded_messages` reads a recording back for the
tools that study a run (``replay``, ``placement``). The file is written atomically
(:mod:`omni_mm.mission.atomic`): until :meth:`McapRecorder.close` the messages go to a hidden
temporary file beside it, so the target is the previous recording or the complete new one.
"""

from pathlib import Path
import re
from typing import Any, BinaryIO, Callable, Dict, Iterator, List, Optional, Sequence, Tuple

from mcap.writer import CompressionType, Writer
from omni_mm.mission.atomic import AtomicFile

PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring', 'time', 'duration'))

SEPARATOR = '=' * 80

_FIELD = re.compile(r'^\s*([A-Za-z][\w/]*)(?:<=\d+)?(?:\[[^\]]*\])?\s+([A-Za-z]\w*)(.*)$')


class RecorderError(RuntimeError):
    """A message definition cannot be found or the file cannot be written."""


def split_type(type_name: str) -> Tuple[str, str]:
    """Return ``(package, Name)`` of ``pkg/msg/Name`` or ``pkg/Name``."""
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise RecorderError(f'not a message type name: {type_name!r}')


def _dependencies(text: str, package: str) -> List[str]:
    """Return the complex field types used in a ``.msg`` text, as ``pkg/Name``, in order."""
    found = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        match = _FIELD.match(line)
        if not match:
            continue
        base, rest = match.group(1), match.group(3)
        if rest.strip().startswith('='):
            continue  # a constant
        if base in PRIMITIVES:
            continue
        if base == 'Header':
            base = 'std_msgs/Header'
        elif '/' not in base:
            base = f'{package}/{base}'
        if base not in found:
            found.append(base)
    return found


def message_definition(type_name: str, share_dirs: Sequence[Path]) -> str:
    """
    Return the full ``ros2msg`` definition of a type, with its dependencies appended.

    :param type_name: e.g. ``nav_msgs/msg/Odometry``
    :param share_dirs: ``share`` folders to search for ``<pkg>/msg/<Name>.msg``
    :raises RecorderError: when a ``.msg`` file is missing
    """
    def read(name: str) -> str:
        package, short = split_type(name)
        for share in share_dirs:
            path = Path(share) / package / 'msg' / f'{short}.msg'
            if path.is_file():
                return path.read_text(encoding='utf-8')
        raise RecorderError(f'no definition of {name} under {", ".join(map(str, share_dirs))}')

    package, short = split_type(type_name)
    main = read(type_name)
    seen = {f'{package}/{short}'}
    order: List[Tuple[str, str]] = []
    stack = list(reversed(_dependencies(main, package)))
    while stack:
        dep = stack.pop()
        if dep in seen:
            continue
        seen.add(dep)
        text = read(dep)
        order.append((dep, text))
        stack.extend(reversed(_dependencies(text, split_type(dep)[0])))
    parts = [main.rstrip('\n')]
    for dep, text in order:
        parts.append(f'{SEPARATOR}\nMSG: {dep}\n{text.rstrip(chr(10))}')
    return '\n'.join(parts) + '\n'


def recorded_messages(path: Path, keep: Callable[[str], bool]) -> Iterator[Tuple[str, Any]]:
    """
    Yield ``(topic, message)`` for the recording's topics that ``keep`` accepts, in log order.

    :raises ValueError: the file is not a readable MCAP recording
    :raises OSError: it cannot be opened
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    try:
        with open(path, 'rb') as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            topics = None if summary is None else [
                c.topic for c in summary.channels.values() if keep(c.topic)]
            for _, channel, _, msg in reader.iter_decoded_messages(topics=topics):
                if topics is not None or keep(channel.topic):
                    yield channel.topic, msg
    except McapError as error:
        raise ValueError(f'{path}: not a readable MCAP recording: {error}') from None


class McapRecorder:
    """
    Write serialized ROS 2 messages to an MCAP file.

    :param path: the ``.mcap`` file (created or replaced when :meth:`close` finishes it)
    :param share_dirs: where the ``.msg`` definitions are
    :param compression: ``zstd``, ``lz4`` or ``none``
    """

    def __init__(self, path: Path, share_dirs: Sequence[Path], *,
                 compression: str = 'zstd') -> None:
        self.path = Path(path)
        self.share_dirs = [Path(p) for p in share_dirs]
        kind = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}[compression]
        self._file = AtomicFile(self.path)
        self._stream: Optional[BinaryIO] = self._file.stream
        try:
            self._writer = Writer(self._stream, compression=kind)
            self._writer.start(profile='ros2', library='omni_mm mission')
        except BaseException:
            self._file.discard()
            raise
        self._schemas: Dict[str, int] = {}
        self._channels: Dict[str, int] = {}
        self._sequence: Dict[str, int] = {}
        self.counts: Dict[str, int] = {}
        self.types: Dict[str, str] = {}

    def add_topic(self, topic: str, type_name: str) -> None:
        """
        Register a topic and its type (``pkg/msg/Name``); a second call is ignored.

        :raises RecorderError: when the type's definition cannot be found
        """
        if topic in self._channels:
            return
        if type_name not in self._schemas:
            text = message_definition(type_name, self.share_dirs)
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding='ros2msg', data=text.encode('utf-8'))
        self._channels[topic] = self._writer.register_channel(
            topic=topic, message_encoding='cdr', schema_id=self._schemas[type_name])
        self.counts[topic] = 0
        self._sequence[topic] = 0
        self.types[topic] = type_name

    def has_topic(self, topic: str) -> bool:
        """Return whether a topic is registered."""
        return topic in self._channels

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: Optional[int] = None) -> None:
        """Write one serialized (CDR) message of a registered topic."""
        if self._stream is None:
            return
        self._writer.add_message(
            channel_id=self._channels[topic], log_time=log_time_ns, data=bytes(data),
            publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
            sequence=self._sequence[topic])
        self._sequence[topic] += 1
        self.counts[topic] += 1

    @property
    def temporary_path(self) -> Path:
        """Return the hidden file the messages go to until :meth:`close`."""
        return self._file.tmp_path

    def close(self) -> Dict[str, int]:
        """
        Finish the file (summary, index) and put it in place; return the message count per topic.

        When finishing fails the temporary file is removed and the target left as it was.
        """
        if self._stream is not None:
            self._stream = None
            try:
                self._writer.finish()
            except BaseException:
                self._file.discard()
                raise
            self._file.commit()
        return dict(self.counts)

    def discard(self) -> None:
        """Drop the recording: remove the temporary file, leave the target as it was."""
        self._stream = None
        self._file.discard()
