# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Who may talk on the team protocol: signatures, team membership, replay windows.

A team shares one secret key (``OMNI_MM_TEAM_KEY_FILE``: the path of a file of at least
:data:`MIN_KEY_BYTES` bytes, readable by its owner only; ``mission`` writes a fresh random one
per run). Every ``team_message`` and ``world_state`` text is signed: the sender encodes the
payload without its ``auth`` field (text *B*), computes ``HMAC-SHA256(key, kind + LF + B)``
and sends *B* with ``,"auth":"<64 hex digits>"`` put before its closing brace. A receiver takes
the exact bytes *B* back by removing that suffix, checks the MAC in constant time, and only then
decodes *B*. The text stays plain JSON (``ros2 topic echo`` shows it as it was).

:class:`TeamGate` is what every reader of ``/team/messages`` puts in front of its logic:
signature (``unsigned``, ``forged``), size and schema (``malformed``), membership
(``unknown_sender``: the team's robot ids, ``OMNI_MM_TEAM_ROBOTS``), then the replay window
(:class:`ReplayWindow`: ``stale``, ``future``, ``replayed``). Each drop is counted per reason.
Without a key the gate accepts unsigned messages (a user running nodes by hand) and says once
that the team is unauthenticated; the membership and replay checks hold with or without a key.
What a member may say (who awards, who switches roles, which ``done`` counts) is checked by the
negotiation itself (:meth:`omni_mm.agent.negotiation.Negotiation.receive`), which holds the
state those checks need.

Pure Python (``hmac``, ``hashlib``): no ROS import here.
"""

from collections import OrderedDict
from dataclasses import dataclass
import hashlib
import hmac
import os
import re
import secrets
import stat
from typing import Dict, Mapping, Optional, Tuple

from omni_mm import msgs
from omni_mm.agent import team_messages as tm
from omni_mm.msgs import PayloadError
from omni_mm.params import ConfigError

#: the environment variable naming the team's key file
KEY_FILE_ENV = 'OMNI_MM_TEAM_KEY_FILE'
#: the environment variable listing the team's robot ids (comma-separated)
ROBOTS_ENV = 'OMNI_MM_TEAM_ROBOTS'
#: the shortest key accepted, bytes (the HMAC-SHA256 block is 64, its output 32)
MIN_KEY_BYTES = 32
MAX_KEY_BYTES = 4096
#: the suffix a signed payload ends with
_SIGNED = re.compile(r',"auth":"([0-9a-f]{64})"\}\s*\Z')
#: the drop reasons of :class:`TeamGate`, in the order they are checked
REASONS = ('unsigned', 'forged', 'malformed', 'unknown_sender', 'stale', 'future', 'replayed')


class TeamKeyError(ConfigError):
    """The team key (file or environment) is unusable: the text says what is wrong."""


@dataclass(frozen=True)
class TeamKey:
    """A team's secret and its public id (first 8 hex digits of its SHA-256)."""

    secret: bytes

    def __post_init__(self) -> None:
        """Check the length of the secret."""
        if not MIN_KEY_BYTES <= len(self.secret) <= MAX_KEY_BYTES:
            raise TeamKeyError(f'team key: {len(self.secret)} bytes, expected '
                               f'{MIN_KEY_BYTES}..{MAX_KEY_BYTES}')

    @property
    def key_id(self) -> str:
        """Return the key's id (safe to log: a hash, not the secret)."""
        return hashlib.sha256(self.secret).hexdigest()[:8]

    def __repr__(self) -> str:
        """Never show the secret."""
        return f'TeamKey(id={self.key_id})'

    def mac(self, kind: str, payload: bytes) -> str:
        """Return the hex HMAC-SHA256 of ``payload`` for payload kind ``kind``."""
        return hmac.new(self.secret, kind.encode('ascii') + b'\n' + payload,
                        hashlib.sha256).hexdigest()


#: the name of the key file ``mission`` writes in its log folder
KEY_FILE_NAME = 'team.key'


def new_key_file(path: str, replace: bool = False) -> TeamKey:
    """
    Write a fresh random key (32 bytes, as 64 hex digits) to ``path``, mode 0600; return it.

    The file is created exclusively: an existing one is an error, or with ``replace`` removed
    first (a key is never reused).
    """
    if replace and os.path.lexists(path):
        os.unlink(path)
    secret = secrets.token_hex(MIN_KEY_BYTES).encode('ascii')
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        os.write(fd, secret + b'\n')
    finally:
        os.close(fd)
    return TeamKey(secret)


def load_key_file(path: str) -> TeamKey:
    """
    Return the key in ``path`` (its bytes without surrounding white space).

    :raises TeamKeyError: when the file is missing, unreadable, readable by others than its owner
        or of a wrong length
    """
    try:
        info = os.stat(path)
        if not stat.S_ISREG(info.st_mode):
            raise TeamKeyError(f'{KEY_FILE_ENV}={path}: not a regular file')
        if info.st_mode & 0o077:
            raise TeamKeyError(f'{KEY_FILE_ENV}={path}: mode {stat.S_IMODE(info.st_mode):04o}, '
                               'the key must be readable by its owner only (chmod 600)')
        with open(path, 'rb') as handle:
            secret = handle.read(MAX_KEY_BYTES + 2).strip()
    except OSError as error:
        raise TeamKeyError(f'{KEY_FILE_ENV}={path}: cannot read it '
                           f'({error.strerror or error})') from None
    try:
        return TeamKey(secret)
    except TeamKeyError as error:
        raise TeamKeyError(f'{KEY_FILE_ENV}={path}: {error}') from None


def key_from_environ(environ: Mapping[str, str] = os.environ) -> Optional[TeamKey]:
    """
    Return the team key named by ``OMNI_MM_TEAM_KEY_FILE``, ``None`` when it is unset or empty.

    :raises TeamKeyError: when it names an unusable file
    """
    path = environ.get(KEY_FILE_ENV, '')
    return load_key_file(path) if path else None


def gate_from_environ(environ: Mapping[str, str] = os.environ, **window) -> 'TeamGate':
    """
    Return the gate of this process: the key and the team of the environment.

    :param window: ``max_age_s``, ``max_ahead_s`` of :class:`TeamGate`
    :raises TeamKeyError: for an unusable key file or team list
    """
    return TeamGate(key_from_environ(environ), robots_from_environ(environ), **window)


def robots_from_environ(environ: Mapping[str, str] = os.environ) -> Tuple[str, ...]:
    """
    Return the team's robot ids from ``OMNI_MM_TEAM_ROBOTS`` (empty: anyone may talk).

    :raises TeamKeyError: for an id that is empty, ``*`` or holds a ``/``
    """
    text = environ.get(ROBOTS_ENV, '').strip()
    if not text:
        return ()
    robots = tuple(r.strip() for r in text.split(','))
    bad = [r for r in robots if not r or r == tm.BROADCAST or '/' in r or len(r) > 64]
    if bad:
        raise TeamKeyError(f'{ROBOTS_ENV}={text!r}: invalid robot ids {bad}')
    return robots


# ------------------------------------------------------------------------ signing
def sign(key: Optional[TeamKey], kind: str, text: str) -> str:
    """
    Return ``text`` (the JSON of one payload of ``kind``, without ``auth``) signed by ``key``.

    With no key the text is returned as it is (an unauthenticated team).
    """
    if key is None:
        return text
    if not text.endswith('}'):
        raise PayloadError(f'{kind}: cannot sign a payload that is not a JSON object')
    return f'{text[:-1]},"auth":"{key.mac(kind, text.encode("utf-8"))}"}}'


def verify(key: Optional[TeamKey], kind: str, text: str) -> Tuple[Optional[str], str]:
    """
    Return ``(the signed text without its auth field, '')`` or ``(None, reason)``.

    ``reason``: ``unsigned`` (no ``auth`` suffix although a key is configured) or ``forged``
    (a MAC that does not match: another key, or altered bytes). Without a key the text is
    returned as it is, its ``auth`` (if any) removed, unchecked.
    """
    if not isinstance(text, str):
        return None, 'malformed'
    match = _SIGNED.search(text)
    if match is None:
        if key is None:
            return text, ''
        return None, 'forged' if '"auth"' in text else 'unsigned'
    body = text[:match.start()] + '}'
    if key is None:
        return body, ''
    if not hmac.compare_digest(match.group(1), key.mac(kind, body.encode('utf-8'))):
        return None, 'forged'
    return body, ''


# ------------------------------------------------------------------------ replay
class ReplayWindow:
    """
    Per-sender replay protection by stamp and sequence number.

    A message is accepted when its stamp is within ``[now - max_age_s, now + max_ahead_s]`` (the
    receiver's clock) and its ``(seq, stamp)`` was not seen before from that sender. What was
    seen is kept for ``max_age_s`` (anything older is stale anyway), at most ``capacity`` per
    sender: when more arrive, the oldest are forgotten and nothing stamped before them is
    accepted any more (a floor), so a bounded memory never reopens the window. Two publishers
    of one robot (negotiation and action selection both send as the robot) and a restarted
    sender (its ``seq`` begins again, with new stamps) are accepted.
    """

    def __init__(self, max_age_s: float = 5.0, max_ahead_s: float = 1.0,
                 capacity: int = 4096, max_senders: int = 256) -> None:
        """Accept stamps ``max_age_s`` behind to ``max_ahead_s`` ahead of the receiver."""
        if not (max_age_s > 0.0 and max_ahead_s >= 0.0 and capacity >= 1):
            raise ValueError('ReplayWindow: max_age_s > 0, max_ahead_s >= 0, capacity >= 1')
        self.max_age_s = float(max_age_s)
        self.max_ahead_s = float(max_ahead_s)
        self.capacity = int(capacity)
        self.max_senders = int(max_senders)
        self._seen: Dict[str, 'OrderedDict[Tuple[int, float], float]'] = {}
        self._floor: Dict[str, float] = {}

    def check(self, sender: str, seq: int, stamp_s: float, now_s: float) -> str:
        """Return ``''`` (accepted, remembered) or the reason: stale, future or replayed."""
        if stamp_s < now_s - self.max_age_s or stamp_s <= self._floor.get(sender, -1e300):
            return 'stale'
        if stamp_s > now_s + self.max_ahead_s:
            return 'future'
        seen = self._seen.get(sender)
        if seen is None:
            if len(self._seen) >= self.max_senders:
                return 'unknown_sender'   # only with no team list: bound the memory anyway
            seen = self._seen[sender] = OrderedDict()
        key = (int(seq), float(stamp_s))
        if key in seen:
            return 'replayed'
        seen[key] = float(stamp_s)
        horizon = now_s - self.max_age_s
        while seen:
            oldest_key, oldest = next(iter(seen.items()))
            full = len(seen) > self.capacity
            if not full and oldest >= horizon:
                break
            del seen[oldest_key]
            if full:   # forgotten before its time: nothing stamped up to it is accepted now
                self._floor[sender] = max(self._floor.get(sender, -1e300), oldest)
        return ''


# ------------------------------------------------------------------------ the gate
class TeamGate:
    """
    The checks every reader of ``/team/messages`` makes before it acts on a message.

    :param key: the team key, ``None`` for an unauthenticated team (unsigned accepted)
    :param robots: the team's robot ids; empty: any sender is accepted
    :param max_age_s: stamps older than this (receiver's clock) are stale
    :param max_ahead_s: stamps further ahead than this are from the future
    """

    def __init__(self, key: Optional[TeamKey], robots: Tuple[str, ...] = (), *,
                 max_age_s: float = 5.0, max_ahead_s: float = 1.0) -> None:
        """Start with nothing seen and every counter at 0."""
        self.key = key
        self.robots = frozenset(robots)
        self.window = ReplayWindow(max_age_s, max_ahead_s)
        self.dropped: Dict[str, int] = {}
        self.accepted = 0

    @property
    def authenticated(self) -> bool:
        """Return whether the gate checks signatures."""
        return self.key is not None

    def _drop(self, reason: str) -> Tuple[None, str]:
        self.dropped[reason] = self.dropped.get(reason, 0) + 1
        return None, reason

    def admit(self, text: str, now_s: float) -> Tuple[Optional[tm.TeamMessage], str]:
        """Return ``(message, '')`` for a message to act on, else ``(None, reason)``."""
        body, reason = verify(self.key, tm.SCHEMA_KIND, text)
        if body is None:
            return self._drop(reason)
        try:
            message = tm.decode(body)
        except PayloadError:
            return self._drop('malformed')
        return self.admit_message(message, now_s)

    def admit_message(self, message: tm.TeamMessage, now_s: float
                      ) -> Tuple[Optional[tm.TeamMessage], str]:
        """Check membership and the replay window of an authenticated, decoded message."""
        if self.robots and message.sender not in self.robots:
            return self._drop('unknown_sender')
        reason = self.window.check(message.sender, message.seq, message.stamp_s, now_s)
        if reason:
            return self._drop(reason)
        self.accepted += 1
        return message, ''

    def sign(self, text: str) -> str:
        """Return a team message text signed with this gate's key (unchanged without one)."""
        return sign(self.key, tm.SCHEMA_KIND, text)

    def encode(self, message: tm.TeamMessage) -> str:
        """Return the signed text of a team message."""
        return self.sign(tm.encode(message))


class WorldStateGate:
    """
    The runner's check of ``/sim/world_state``: signed by the simulator, time never going back.

    A world state whose stamp is older than the last one accepted is dropped as ``replayed``
    (the simulator publishes them in time order); ``stamp_s`` must also be a finite number.
    """

    def __init__(self, key: Optional[TeamKey]) -> None:
        """Start with nothing accepted."""
        self.key = key
        self.dropped: Dict[str, int] = {}
        self.last_stamp_s = -1.0
        self._last_step = -1

    def _drop(self, reason: str) -> Tuple[None, str]:
        self.dropped[reason] = self.dropped.get(reason, 0) + 1
        return None, reason

    def admit(self, text: str) -> Tuple[Optional[dict], str]:
        """Return ``(the payload as plain JSON values, '')`` or ``(None, reason)``."""
        body, reason = verify(self.key, 'world_state', text)
        if body is None:
            return self._drop(reason)
        try:
            data = msgs.decode_dict('world_state', body)
        except PayloadError:
            return self._drop('malformed')
        stamp, step = float(data['stamp_s']), int(data['step'])
        if (stamp, step) < (self.last_stamp_s, self._last_step):
            return self._drop('replayed')
        self.last_stamp_s, self._last_step = stamp, step
        return data, ''


def signed_world_state(key: Optional[TeamKey], text: str) -> str:
    """Return a ``world_state`` text signed with ``key`` (unchanged without one)."""
    return sign(key, 'world_state', text)
