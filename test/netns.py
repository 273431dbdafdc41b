# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Test hosts on one machine: a Linux network namespace per robot and one for the simulator.

:class:`NetLab` builds a private network that exists only inside its namespaces: a hub
namespace holding a bridge, and one namespace per host (``sim``, ``robot1`` ...), each joined to
the bridge by a veth pair and given an address in :data:`SUBNET` (nothing is added to the
host's own namespace, so that traffic never leaves them). Every host namespace has an nftables
table ``omni_mm_lab`` with named counters of the packets its ``eth0`` sends and receives (and
drops), and two empty chains, ``faults_in`` and ``faults_out``, where :meth:`NetLab.loss`
(``numgen random mod 100 < P drop``) and :meth:`NetLab.partition` (``ip saddr/daddr ... drop``)
put their rules; :meth:`NetLab.heal` flushes them.

DDS between the hosts: processes started with :meth:`NetLab.popen` get
``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` (Fast DDS' shared-memory transport would otherwise carry
the data through the one ``/dev/shm`` of the machine, past the network) and
``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (multicast discovery on the bridge; every namespace
has a multicast route on its ``eth0``).

:meth:`NetLab.close` always tears everything down: every process still in a namespace is
killed (SIGINT, SIGTERM, then SIGKILL, bounded waits), then the namespaces (which removes their
veths and the bridge) are deleted. :func:`unavailable` says why a lab cannot be built here
(not root, no ``ip`` or ``nft``, namespaces refused), for a clear skip.

Delay without netem (this kernel has none): :meth:`NetLab.delay` queues the packets a host
sends to chosen peers (an ``iptables-legacy`` ``NFQUEUE`` rule: nftables' own ``queue``
expression is not built into this kernel, the legacy target is) and runs test/netdelay.py in
that namespace, which accepts each one ``delay_ms`` after it was queued;
:func:`delay_unavailable` says why it cannot be done here.
"""

import json
import os
from pathlib import Path
import re
import select
import shutil
import signal
import subprocess
import sys
import time
from typing import Dict, List, Optional, Sequence

#: the private test subnet (first three octets); hosts get .1, .2 ...
SUBNET = '10.213.0'
TABLE = 'omni_mm_lab'
NFT_RULESET = """
table inet omni_mm_lab {
    counter rx { }
    counter tx { }
    counter rx_faulted { }
    counter rx_dropped { }
    counter tx_dropped { }
    chain faults_in { }
    chain faults_out { }
    chain input {
        type filter hook input priority 0; policy accept;
        iifname "eth0" counter name rx
        iifname "eth0" jump faults_in
    }
    chain output {
        type filter hook output priority 0; policy accept;
        oifname "eth0" counter name tx
        oifname "eth0" jump faults_out
    }
}
"""


def _run(argv: Sequence[str], check: bool = True, timeout_s: float = 10.0,
         stdin: Optional[str] = None) -> subprocess.CompletedProcess:
    result = subprocess.run(list(argv), input=stdin, capture_output=True, text=True,
                            timeout=timeout_s)
    if check and result.returncode != 0:
        raise RuntimeError(f'{" ".join(argv)}: exit {result.returncode}: '
                           f'{result.stderr.strip()}')
    return result


def unavailable() -> Optional[str]:
    """Return why network namespaces cannot be built here, or ``None`` when they can."""
    if os.geteuid() != 0:
        return 'network namespaces need root (ip netns add)'
    for tool, package in (('ip', 'iproute2'), ('nft', 'nftables')):
        if shutil.which(tool) is None:
            return f'{tool} not found (install the Debian package {package})'
    probe = f'omni_mm_probe{os.getpid()}'
    try:
        result = _run(['ip', 'netns', 'add', probe], check=False)
        if result.returncode != 0:
            return f'ip netns add refused: {result.stderr.strip()}'
        result = _run(['ip', 'netns', 'exec', probe, 'nft', '-f', '-'], check=False,
                      stdin=NFT_RULESET)
        if result.returncode != 0:
            return f'nftables refused in a namespace: {result.stderr.strip()}'
    finally:
        _run(['ip', 'netns', 'del', probe], check=False)
    return None


#: the delay program run inside a namespace by :meth:`NetLab.delay`
NETDELAY = Path(__file__).with_name('netdelay.py')


def delay_unavailable() -> Optional[str]:
    """Return why :meth:`NetLab.delay` cannot work here, or ``None`` when it can."""
    reason = unavailable()
    if reason is not None:
        return reason
    if shutil.which('iptables-legacy') is None:
        return ('iptables-legacy not found (install the Debian package iptables): the delay '
                "queues packets with its NFQUEUE target, nftables' queue expression is often "
                'not built into the kernel')
    return None


class NetLab:
    """A hub namespace with a bridge and one namespace per host; see the module doc."""

    def __init__(self, hosts: Sequence[str], tag: Optional[str] = None) -> None:
        """Name the namespaces of ``hosts`` (built by :meth:`build`)."""
        if len(set(hosts)) != len(hosts) or not hosts:
            raise ValueError(f'hosts must be distinct and not empty, got {list(hosts)}')
        self.tag = tag or f'omm{os.getpid() % 100000}'
        self.hub = f'{self.tag}-hub'
        self.namespaces: Dict[str, str] = {h: f'{self.tag}-{h}' for h in hosts}
        self.addresses: Dict[str, str] = {h: f'{SUBNET}.{i + 1}' for i, h in enumerate(hosts)}
        self.procs: List[subprocess.Popen] = []
        self._built: List[str] = []
        self.delayers: Dict[str, subprocess.Popen] = {}

    def __enter__(self) -> 'NetLab':
        try:
            self.build()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def build(self) -> None:
        """Create the namespaces, the bridge, the veths, the addresses and the nftables table."""
        _run(['ip', 'netns', 'add', self.hub])
        self._built.append(self.hub)
        hub = ['ip', '-n', self.hub]
        _run([*hub, 'link', 'add', 'br0', 'type', 'bridge'])
        _run([*hub, 'link', 'set', 'br0', 'up'])
        _run([*hub, 'link', 'set', 'lo', 'up'])
        for i, (host, ns) in enumerate(self.namespaces.items()):
            _run(['ip', 'netns', 'add', ns])
            self._built.append(ns)
            port = f'v{i}'
            _run([*hub, 'link', 'add', port, 'type', 'veth', 'peer', 'name', 'eth0',
                  'netns', ns])
            _run([*hub, 'link', 'set', port, 'master', 'br0', 'up'])
            inside = ['ip', '-n', ns]
            _run([*inside, 'addr', 'add', f'{self.addresses[host]}/24', 'dev', 'eth0'])
            _run([*inside, 'link', 'set', 'eth0', 'up', 'multicast', 'on'])
            _run([*inside, 'link', 'set', 'lo', 'up'])
            _run([*inside, 'route', 'add', '224.0.0.0/4', 'dev', 'eth0'])
            _run(['ip', 'netns', 'exec', ns, 'nft', '-f', '-'], stdin=NFT_RULESET)

    def _nft(self, host: str, *args: str) -> str:
        return _run(['ip', 'netns', 'exec', self.namespaces[host], 'nft', *args]).stdout

    def loss(self, host: str, percent: int, peers: Sequence[str] = ()) -> None:
        """
        Drop ``percent`` % of ``host``'s packets at random.

        Without ``peers``: of every packet its link carries, each way. With ``peers``: of every
        packet it receives from one of them (so each packet between two hosts that both name
        the other is lost once with that chance); counted in ``rx_faulted``.
        """
        if not 0 < percent <= 100:
            raise ValueError(f'loss percent must be in (0, 100], got {percent}')
        drop = ['numgen', 'random', 'mod', '100', '<', str(percent), 'counter', 'name']
        if not peers:
            for chain, counter in (('faults_in', 'rx_dropped'), ('faults_out', 'tx_dropped')):
                self._nft(host, 'add', 'rule', 'inet', TABLE, chain, *drop, counter, 'drop')
            return
        for peer in peers:
            match = ['ip', 'saddr', self.addresses[peer]]
            self._nft(host, 'add', 'rule', 'inet', TABLE, 'faults_in', *match, 'counter',
                      'name', 'rx_faulted')
            self._nft(host, 'add', 'rule', 'inet', TABLE, 'faults_in', *match, *drop,
                      'rx_dropped', 'drop')

    def partition(self, host: str, peers: Sequence[str]) -> None:
        """Drop every packet between ``host`` and each of ``peers`` (both ways)."""
        for peer in peers:
            address = self.addresses[peer]
            self._nft(host, 'add', 'rule', 'inet', TABLE, 'faults_in', 'ip', 'saddr', address,
                      'counter', 'name', 'rx_dropped', 'drop')
            self._nft(host, 'add', 'rule', 'inet', TABLE, 'faults_out', 'ip', 'daddr', address,
                      'counter', 'name', 'tx_dropped', 'drop')

    def drop_multicast(self, host: str) -> None:
        """Drop every multicast packet ``host`` sends or receives (discovery by multicast)."""
        for chain in ('faults_in', 'faults_out'):
            self._nft(host, 'add', 'rule', 'inet', TABLE, chain, 'ip', 'daddr', '224.0.0.0/4',
                      'drop')

    def delay(self, host: str, delay_ms: float, peers: Sequence[str],
              ready_s: float = 10.0) -> None:
        """
        Delay every packet ``host`` sends to one of ``peers`` by ``delay_ms``.

        Each way: call it for both hosts. Once per host; :meth:`undelay` ends it.

        :raises RuntimeError: the rule or the delay program refused (the reason)
        """
        if host in self.delayers:
            raise RuntimeError(f'{host} is delayed already')
        ns = self.namespaces[host]
        for peer in peers:
            _run(['ip', 'netns', 'exec', ns, 'iptables-legacy', '-A', 'OUTPUT', '-d',
                  self.addresses[peer], '-j', 'NFQUEUE', '--queue-num', '0',
                  '--queue-bypass'])
        proc = subprocess.Popen(['ip', 'netns', 'exec', ns, sys.executable, str(NETDELAY),
                                 '--queue', '0', '--delay-ms', f'{delay_ms:g}'],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                start_new_session=True)
        self.procs.append(proc)
        self.delayers[host] = proc
        ready, _, _ = select.select([proc.stdout], [], [], ready_s)
        line = proc.stdout.readline().strip() if ready else ''
        if line != 'ready':
            raise RuntimeError(f'delay in {host}: {line or "no answer"} '
                               f'(exit {proc.poll()})')

    def undelay(self, host: str) -> int:
        """End the delay of ``host`` (held packets go out); return how many were delayed."""
        proc = self.delayers.pop(host)
        _run(['ip', 'netns', 'exec', self.namespaces[host], 'iptables-legacy', '-F', 'OUTPUT'],
             check=False)
        self.stop(proc, wait_s=5.0)
        out = proc.stdout.read() if proc.stdout else ''
        match = re.search(r'delayed ([0-9]+)', out)
        return int(match.group(1)) if match else 0

    def heal(self, host: str) -> None:
        """Remove every loss and partition rule of ``host``."""
        for chain in ('faults_in', 'faults_out'):
            self._nft(host, 'flush', 'chain', 'inet', TABLE, chain)

    def counters(self, host: str) -> Dict[str, int]:
        """Return ``host``'s packet counters: rx, tx, rx_faulted, rx_dropped, tx_dropped."""
        data = json.loads(self._nft(host, '-j', 'list', 'counters', 'table', 'inet', TABLE))
        out = {}
        for item in data.get('nftables', []):
            counter = item.get('counter')
            if counter is not None:
                out[counter['name']] = int(counter['packets'])
        return out

    def env(self, base: Dict[str, str]) -> Dict[str, str]:
        """Return ``base`` with DDS over UDP on the lab's subnet."""
        env = dict(base)
        env['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
        env.pop('ROS_STATIC_PEERS', None)
        env['RMW_IMPLEMENTATION'] = 'rmw_fastrtps_cpp'
        env['PYTHONUNBUFFERED'] = '1'
        return env

    def popen(self, host: str, argv: Sequence[str], env: Dict[str, str], log: Path,
              **kwargs) -> subprocess.Popen:
        """Start ``argv`` in ``host``'s namespace (own session), output to ``log``."""
        log.parent.mkdir(parents=True, exist_ok=True)
        handle = open(log, 'w')
        try:
            proc = subprocess.Popen(['ip', 'netns', 'exec', self.namespaces[host], *argv],
                                    env=self.env(env), stdout=handle,
                                    stderr=subprocess.STDOUT, start_new_session=True,
                                    **kwargs)
        finally:
            handle.close()
        self.procs.append(proc)
        return proc

    def pids(self) -> List[int]:
        """Return the pids of every process still in one of the lab's namespaces."""
        pids = []
        for ns in self._built:
            result = _run(['ip', 'netns', 'pids', ns], check=False)
            pids += [int(p) for p in result.stdout.split()]
        return pids

    def leftovers(self) -> List[str]:
        """Return the lab's namespaces and processes that still exist (after :meth:`close`)."""
        listed = _run(['ip', 'netns', 'list'], check=False).stdout.split()
        names = set(self.namespaces.values()) | {self.hub}
        left = [f'namespace {n}' for n in listed if n in names]
        return left + [f'pid {p.pid}' for p in self.procs if p.poll() is None]

    def shm_maps(self) -> set:
        """Return the Fast DDS ``/dev/shm`` files mapped by the processes in the namespaces."""
        files = set()
        for pid in self.pids():
            try:
                maps = Path(f'/proc/{pid}/maps').read_text()
            except OSError:
                continue            # exited meanwhile
            files.update(line.split(None, 5)[5] for line in maps.splitlines()
                         if len(line.split(None, 5)) == 6 and '/dev/shm/' in line
                         and re.search(r'/dev/shm/(sem\.)?fast', line))
        return files

    @staticmethod
    def stop(proc: subprocess.Popen, wait_s: float = 20.0) -> Optional[int]:
        """Stop one process group: SIGINT, then SIGTERM, then SIGKILL; return its exit code."""
        for signum, wait in ((signal.SIGINT, wait_s), (signal.SIGTERM, 5.0),
                             (signal.SIGKILL, 5.0)):
            if proc.poll() is not None:
                break
            try:
                os.killpg(proc.pid, signum)
            except ProcessLookupError:
                break
            try:
                proc.wait(timeout=wait)
            except subprocess.TimeoutExpired:
                continue
        return proc.poll()

    def close(self) -> None:
        """Stop every process, kill what is left in the namespaces, delete the namespaces."""
        for host in list(self.delayers):
            self.undelay(host)
        for proc in reversed(self.procs):
            self.stop(proc)
        deadline = time.monotonic() + 10.0
        for signum in (signal.SIGTERM, signal.SIGKILL):
            for pid in self.pids():
                try:
                    os.kill(pid, signum)
                except ProcessLookupError:
                    pass
            while self.pids() and time.monotonic() < deadline:
                time.sleep(0.1)
            if not self.pids():
                break
        for ns in reversed(self._built):
            _run(['ip', 'netns', 'del', ns], check=False)
        self._built.clear()
