# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
A fixed delay on chosen packets of one network namespace, without netem: nftables + NFQUEUE.

An nftables rule (:meth:`netns.NetLab.delay`) hands the packets to delay to queue ``N``
(``queue num N bypass``: accepted as usual while nobody listens); this program, run inside the
same namespace (``ip netns exec NS python test/netdelay.py --queue N --delay-ms 100``), binds
that queue over netlink (``NETLINK_NETFILTER``, the ``nfnetlink_queue`` messages) and accepts
each packet ``delay`` seconds after the kernel queued it. Only the packet's metadata comes up
(copy mode ``meta``): the payload stays in the kernel, which holds the packet meanwhile; the
queue is fail-open (a full queue accepts rather than drops). Constant delay keeps the order.

It prints ``ready`` once bound, and on SIGINT/SIGTERM accepts what it still holds, prints the
count of packets delayed (and of receive overruns) and exits. Pure standard library.
"""

import argparse
import collections
import select
import signal
import socket
import struct
import sys
import time

NETLINK_NETFILTER = 12
NFNL_SUBSYS_QUEUE = 3
NFQNL_MSG_PACKET, NFQNL_MSG_VERDICT, NFQNL_MSG_CONFIG = 0, 1, 2
NFQA_CFG_CMD, NFQA_CFG_PARAMS, NFQA_CFG_QUEUE_MAXLEN, NFQA_CFG_MASK, NFQA_CFG_FLAGS = (
    1, 2, 3, 4, 5)
NFQNL_CFG_CMD_BIND = 1
NFQNL_COPY_META = 1
NFQA_CFG_F_FAIL_OPEN = 1
NFQA_PACKET_HDR, NFQA_VERDICT_HDR = 1, 2
NF_ACCEPT = 1
NLM_F_REQUEST, NLM_F_ACK = 1, 4
NLMSG_ERROR = 2
_NLMSG = struct.Struct('=IHHII')      # length, type, flags, seq, port id (host order)
_NFGEN = struct.Struct('=BBH')        # family, version, queue number (big endian, packed below)


def _attr(kind: int, data: bytes) -> bytes:
    raw = struct.pack('=HH', 4 + len(data), kind) + data
    return raw + b'\0' * (-len(raw) % 4)


def _message(msg: int, queue: int, attrs: bytes, flags: int, seq: int) -> bytes:
    body = struct.pack('=BB', socket.AF_UNSPEC, 0) + struct.pack('>H', queue) + attrs
    return _NLMSG.pack(_NLMSG.size + len(body), (NFNL_SUBSYS_QUEUE << 8) | msg, flags, seq,
                       0) + body


def _attrs(data: bytes):
    """Yield (type, payload) of each netlink attribute in ``data``."""
    offset = 0
    while offset + 4 <= len(data):
        length, kind = struct.unpack_from('=HH', data, offset)
        if length < 4:
            return
        yield kind & 0x3fff, data[offset + 4:offset + length]
        offset += (length + 3) & ~3


class DelayQueue:
    """One bound NFQUEUE whose packets are accepted ``delay_s`` after they were queued."""

    def __init__(self, queue: int, delay_s: float, maxlen: int = 4096) -> None:
        """Open the netlink socket and bind ``queue`` (copy mode meta, fail-open)."""
        self.queue, self.delay_s = queue, delay_s
        self.sock = socket.socket(socket.AF_NETLINK, socket.SOCK_RAW, NETLINK_NETFILTER)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.sock.bind((0, 0))
        self.held = collections.deque()
        self.delayed = 0
        self.overruns = 0
        self._seq = 0
        self._config(_attr(NFQA_CFG_CMD, struct.pack('>BBH', NFQNL_CFG_CMD_BIND, 0,
                                                     socket.AF_INET)))
        self._config(_attr(NFQA_CFG_PARAMS, struct.pack('>IB', 0, NFQNL_COPY_META))
                     + _attr(NFQA_CFG_QUEUE_MAXLEN, struct.pack('>I', maxlen))
                     + _attr(NFQA_CFG_MASK, struct.pack('>I', NFQA_CFG_F_FAIL_OPEN))
                     + _attr(NFQA_CFG_FLAGS, struct.pack('>I', NFQA_CFG_F_FAIL_OPEN)))

    def _config(self, attrs: bytes) -> None:
        """Send one config message and check the kernel's acknowledgement."""
        self._seq += 1
        self.sock.send(_message(NFQNL_MSG_CONFIG, self.queue, attrs, NLM_F_REQUEST | NLM_F_ACK,
                                self._seq))
        while True:
            data = self.sock.recv(65536)
            length, kind, _, seq, _ = _NLMSG.unpack_from(data)
            if kind == NLMSG_ERROR and seq == self._seq:
                (error,) = struct.unpack_from('=i', data, _NLMSG.size)
                if error != 0:
                    raise OSError(-error, f'nfnetlink_queue config refused (queue {self.queue})')
                return

    def _verdict(self, packet_id: int) -> None:
        self.sock.send(_message(NFQNL_MSG_VERDICT, self.queue, _attr(
            NFQA_VERDICT_HDR, struct.pack('>II', NF_ACCEPT, packet_id)), NLM_F_REQUEST, 0))

    def _receive(self, now: float) -> None:
        data = self.sock.recv(1 << 16)
        offset = 0
        while offset + _NLMSG.size <= len(data):
            length, kind, _, _, _ = _NLMSG.unpack_from(data, offset)
            if length < _NLMSG.size:
                break
            if kind == (NFNL_SUBSYS_QUEUE << 8) | NFQNL_MSG_PACKET:
                body = data[offset + _NLMSG.size + _NFGEN.size:offset + length]
                for attr, payload in _attrs(body):
                    if attr == NFQA_PACKET_HDR:
                        (packet_id,) = struct.unpack_from('>I', payload)
                        self.held.append((now + self.delay_s, packet_id))
            offset += (length + 3) & ~3

    def run(self, stop: list) -> None:
        """Hold and release packets until ``stop[0]``; then release every held one."""
        while not stop[0]:
            now = time.monotonic()
            while self.held and self.held[0][0] <= now:
                self._verdict(self.held.popleft()[1])
                self.delayed += 1
            wait = max(0.0, self.held[0][0] - now) if self.held else 0.2
            try:
                ready, _, _ = select.select([self.sock], [], [], wait)
            except InterruptedError:
                continue
            if ready:
                try:
                    self._receive(time.monotonic())
                except OSError:     # ENOBUFS: messages lost (their packets stay queued)
                    self.overruns += 1
        while self.held:
            self._verdict(self.held.popleft()[1])
            self.delayed += 1


def main(argv=None) -> int:
    """Parse the options, bind the queue, delay until SIGINT or SIGTERM."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--queue', type=int, default=0)
    parser.add_argument('--delay-ms', type=float, required=True)
    opts = parser.parse_args(argv)
    if not 0.0 <= opts.delay_ms <= 10000.0:
        parser.error(f'--delay-ms {opts.delay_ms}: expected 0 to 10000')
    stop = [False]

    def handle(signum, frame):
        stop[0] = True
    signal.signal(signal.SIGINT, handle)
    signal.signal(signal.SIGTERM, handle)
    queue = DelayQueue(opts.queue, opts.delay_ms / 1000.0)
    print('ready', flush=True)
    queue.run(stop)
    print(f'delayed {queue.delayed}, overruns {queue.overruns}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
