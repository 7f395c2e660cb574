"""Two "hosts" on this machine for the tests and the bench: two network namespaces joined by a
veth pair, made for one use and removed after it, whatever happened (docs/two_machines.md).

Each namespace has its loopback and one end of the pair; DDS between them goes over UDP only
(FASTDDS_BUILTIN_TRANSPORTS=UDPv4: the namespaces share /dev/shm, so Fast DDS's shared memory
would otherwise carry the data past the link). Faults are the link going down and random loss
with nftables (`numgen random`), dropped on each side's way in.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path
import time
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Dict, Iterator, List, Optional, Sequence

PREFIX = 'fjedr_h'  # every namespace and link this module makes starts so: a leftover is found
UDP_ONLY = {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
NFT_TABLE = 'fjedr_loss'
REPO = Path(__file__).resolve().parent.parent
DOMAIN = '7'  # the namespaces are their own network: no other run can be in it


class HostsUnavailable(RuntimeError):
    """Network namespaces cannot be made here (not root, no iproute2, or the kernel refuses)."""


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(['ip', *args], capture_output=True, text=True, check=check)


def why_unavailable() -> Optional[str]:
    """Why two hosts cannot be made on this machine, or None if they can."""
    if shutil.which('ip') is None:
        return 'no `ip` command (Debian package iproute2)'
    if os.geteuid() != 0:
        return 'network namespaces need root (the CI runs as root)'
    return None


def nft_unavailable() -> Optional[str]:
    """Why random packet loss cannot be made (no nft), or None."""
    if shutil.which('nft') is None:
        return 'no `nft` command (Debian package nftables; .ci/run installs it)'
    return None


def remove_leftovers() -> None:
    """Namespaces of this module whose making process is gone (its test killed before the
    clean-up)."""
    listed = _ip('netns', 'list', check=False).stdout.split()
    for name in listed:
        if not name.startswith(PREFIX):
            continue
        pid = name[len(PREFIX) :].split('_')[0]
        if pid.isdigit() and not os.path.exists(f'/proc/{pid}'):
            _kill_inside(name)
            _ip('netns', 'del', name, check=False)


def _kill_inside(namespace: str) -> None:
    pids = _ip('netns', 'pids', namespace, check=False).stdout.split()
    for pid in pids:
        try:
            os.kill(int(pid), signal.SIGKILL)
        except (ProcessLookupError, ValueError):
            pass


class TwoHosts:
    """`rig` and `control`, each a namespace with one end of a veth pair; `address[side]`."""

    def __init__(self, subnet: int = 0) -> None:
        tag = f'{PREFIX}{os.getpid()}_{subnet}'
        self.namespace = {'rig': f'{tag}_r', 'control': f'{tag}_c'}
        # interface names are at most 15 characters
        short = f'fjh{os.getpid() % 100000}{subnet % 10}'
        self.link = {'rig': f'{short}r', 'control': f'{short}c'}
        base = f'10.{200 + subnet % 50}.{os.getpid() % 250}'
        self.address = {'rig': f'{base}.1', 'control': f'{base}.2'}
        self.processes: List[subprocess.Popen] = []
        # a third machine, made by add_outsider: wired to the rig alone, on its own subnet
        self.outsider: Optional[str] = None
        self.outsider_link = {'rig': f'{short}i', 'outsider': f'{short}o'}
        near = f'10.{150 + subnet % 50}.{os.getpid() % 250}'
        self.outsider_address = {'rig': f'{near}.1', 'outsider': f'{near}.2'}

    def other(self, side: str) -> str:
        return 'control' if side == 'rig' else 'rig'

    def create(self) -> None:
        problem = why_unavailable()
        if problem:
            raise HostsUnavailable(problem)
        remove_leftovers()
        try:
            for side, ns in self.namespace.items():
                _ip('netns', 'add', ns)
            _ip(
                'link',
                'add',
                self.link['rig'],
                'type',
                'veth',
                'peer',
                'name',
                self.link['control'],
            )
            for side, ns in self.namespace.items():
                dev = self.link[side]
                _ip('link', 'set', dev, 'netns', ns)
                _ip('-n', ns, 'addr', 'add', f'{self.address[side]}/24', 'dev', dev)
                _ip('-n', ns, 'link', 'set', dev, 'up')
                _ip('-n', ns, 'link', 'set', 'lo', 'up')
            self._static_neighbours()
        except subprocess.CalledProcessError as exc:
            self.remove()
            raise HostsUnavailable(f'{" ".join(exc.cmd)}: {exc.stderr.strip()}') from exc

    def add_outsider(self) -> None:
        """A third host, one veth pair to the rig (the rig's second interface): a machine on the
        lab network that is neither side."""
        self.outsider = self.namespace['rig'][:-2] + '_o'
        try:
            _ip('netns', 'add', self.outsider)
            rig_end, far_end = self.outsider_link['rig'], self.outsider_link['outsider']
            _ip('link', 'add', rig_end, 'type', 'veth', 'peer', 'name', far_end)
            for ns, dev, address in (
                (self.namespace['rig'], rig_end, self.outsider_address['rig']),
                (self.outsider, far_end, self.outsider_address['outsider']),
            ):
                _ip('link', 'set', dev, 'netns', ns)
                _ip('-n', ns, 'addr', 'add', f'{address}/24', 'dev', dev)
                _ip('-n', ns, 'link', 'set', dev, 'up')
            _ip('-n', self.outsider, 'link', 'set', 'lo', 'up')
        except subprocess.CalledProcessError as exc:
            raise HostsUnavailable(f'{" ".join(exc.cmd)}: {exc.stderr.strip()}') from exc

    def _static_neighbours(self) -> None:
        """Each side knows the other's MAC address for good: after a link cut the kernel would
        re-resolve it only at its next ARP retry (up to 1 s later), which is the network's delay,
        not the graph's. A link taken down flushes them: set_link restores them."""
        for side, ns in self.namespace.items():
            other = self.other(side)
            shown = _ip('-n', self.namespace[other], '-j', 'link', 'show', self.link[other])
            mac = json.loads(shown.stdout)[0]['address']
            _ip(
                '-n',
                ns,
                'neigh',
                'replace',
                self.address[other],
                'lladdr',
                mac,
                'dev',
                self.link[side],
                'nud',
                'permanent',
            )

    def remove(self) -> None:
        """Every process started here, then the namespaces (the veth pair goes with them)."""
        for p in self.processes:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        for p in self.processes:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
        for ns in self._namespaces():
            _kill_inside(ns)
            _ip('netns', 'del', ns, check=False)

    def _namespaces(self) -> List[str]:
        return [*self.namespace.values(), *([self.outsider] if self.outsider else [])]

    def exists(self) -> Dict[str, bool]:
        """What of these hosts is still on the machine (for the clean-up check)."""
        listed = set(_ip('netns', 'list', check=False).stdout.split())
        links = _ip('-o', 'link', 'show', check=False).stdout
        devices = [*self.link.values(), *(self.outsider_link.values() if self.outsider else [])]
        return {
            **{ns: ns in listed for ns in self._namespaces()},
            **{dev: f' {dev}@' in links or f' {dev}:' in links for dev in devices},
        }

    def command(self, side: str, argv: Sequence[str], env: Dict[str, str]) -> List[str]:
        """`argv` run on `side` ('rig', 'control' or 'outsider'), with `env` (and UDP only) in
        its environment."""
        settings = [f'{k}={v}' for k, v in {**env, **UDP_ONLY}.items()]
        namespace = self.outsider if side == 'outsider' else self.namespace[side]
        return ['ip', 'netns', 'exec', str(namespace), 'env', *settings, *argv]

    def start(
        self, side: str, argv: Sequence[str], env: Dict[str, str], log_path
    ) -> subprocess.Popen:
        """Start `argv` on `side` in its own process group, output into `log_path`."""
        with open(log_path, 'w', encoding='utf-8') as log:
            p = subprocess.Popen(
                self.command(side, argv, env),
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            )
        self.processes.append(p)
        return p

    def experiment_command(self, side: str, out, *options: str, peer: bool = True) -> List[str]:
        """fjedr-experiment's half for `side` (this checkout's code), in domain DOMAIN, its JSON
        line printed; `peer`: the other host by --peer, else multicast on the subnet."""
        argv = [
            sys.executable,
            '-m',
            'fjedr_ros.cli.experiment',
            '--side',
            side,
            '--domain-id',
            DOMAIN,
            '--json',
            '--out',
            str(out),
            *options,
        ]
        if peer:
            argv += ['--peer', self.address[self.other(side)]]
        return argv

    def run_both(
        self,
        folder: Path,
        options: Sequence[str],
        timeout: float = 400,
        peer: bool = True,
        rig_options: Sequence[str] = (),
        control_options: Sequence[str] = (),
    ):
        """Both sides of one experiment, out folders `folder`/rig and `folder`/control; (exit
        statuses, {side: (stdout+stderr text, out folder)})."""
        started = {}
        for side, extra in (('rig', rig_options), ('control', control_options)):
            out, log = Path(folder) / side, Path(folder) / f'{side}.txt'
            argv = self.experiment_command(side, out, *options, *extra, peer=peer)
            started[side] = (self.start(side, argv, {'PYTHONPATH': str(REPO)}, log), log, out)
        codes = wait_all([p for p, _, _ in started.values()], timeout)
        texts = {side: (log.read_text(), out) for side, (_, log, out) in started.items()}
        return dict(zip(started, codes)), texts

    def firewall(self, side: str, *args: str) -> subprocess.CompletedProcess:
        """fjedr-firewall with `args` on `side`."""
        argv = [sys.executable, '-m', 'fjedr_ros.cli.firewall', *args]
        return subprocess.run(
            self.command(side, argv, {'PYTHONPATH': str(REPO)}),
            capture_output=True,
            text=True,
            timeout=60,
        )

    # -- faults ------------------------------------------------------------------------------
    def set_link(self, up: bool, side: str = 'rig') -> None:
        """The link down (or up again), from `side`'s end: both directions stop."""
        _ip('-n', self.namespace[side], 'link', 'set', self.link[side], 'up' if up else 'down')
        if up:
            self._static_neighbours()

    def describe(self) -> str:
        """These hosts as JSON, for a helper in a namespace to act on them (link_cut.py)."""
        return json.dumps(
            {'namespace': self.namespace, 'link': self.link, 'address': self.address}
        )

    @classmethod
    def described(cls, text: str) -> 'TwoHosts':
        hosts = cls.__new__(cls)
        d = json.loads(text)
        hosts.namespace, hosts.link, hosts.address = d['namespace'], d['link'], d['address']
        hosts.processes = []
        return hosts

    def cut_at(self, plant_time: float, seconds: float, log_path) -> subprocess.Popen:
        """The link down for `seconds` once the rig's plant's clock passes `plant_time` (a helper
        on the rig's host hears its /clock there: test/link_cut.py); it prints, as a JSON line, the
        plant times between which the link went down (`down`, `down_by`) and up again (`up`,
        `up_by`)."""
        argv = [
            sys.executable,
            str(Path(__file__).with_name('link_cut.py')),
            self.describe(),
            f'{plant_time:g}',
            f'{seconds:g}',
        ]
        return self.start(
            'rig',
            argv,
            {
                'ROS_DOMAIN_ID': DOMAIN,
                'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
                'PYTHONPATH': str(Path(__file__).resolve().parent.parent),
            },
            log_path,
        )

    def drop_randomly(self, percent: float) -> None:
        """Each packet coming in on either side's link is dropped with probability `percent` %."""
        for side, ns in self.namespace.items():
            subprocess.run(
                ['ip', 'netns', 'exec', ns, 'nft', '-f', '-'],
                input=(
                    f'table inet {NFT_TABLE} {{\n'
                    '  chain input {\n'
                    '    type filter hook input priority 0; policy accept;\n'
                    f'    iifname "{self.link[side]}" numgen random mod 10000 < '
                    f'{round(percent * 100)} counter drop\n'
                    '  }\n'
                    '}\n'
                ),
                capture_output=True,
                text=True,
                check=True,
            )

    def dropped(self) -> Dict[str, int]:
        """Packets dropped so far on each side's way in (the nftables counter)."""
        out = {}
        for side, ns in self.namespace.items():
            text = subprocess.run(
                ['ip', 'netns', 'exec', ns, 'nft', 'list', 'table', 'inet', NFT_TABLE],
                capture_output=True,
                text=True,
            ).stdout
            words = text.split()
            out[side] = int(words[words.index('packets') + 1]) if 'packets' in words else 0
        return out


@contextmanager
def two_hosts(subnet: int = 0) -> Iterator[TwoHosts]:
    """Two hosts for the block, removed after it even when it fails (HostsUnavailable if they
    cannot be made)."""
    hosts = TwoHosts(subnet)
    hosts.create()
    try:
        yield hosts
    finally:
        hosts.remove()


def wait_for_text(path, text: str, timeout: float) -> bool:
    """Until the file at `path` holds `text` (a node's log line), at most `timeout` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text(errors='replace'):
            return True
        time.sleep(0.05)
    return False


def wait_all(processes: Sequence[subprocess.Popen], timeout: float) -> List[Optional[int]]:
    """Each process's exit status, None for one still running after `timeout` s in all."""
    deadline = time.monotonic() + timeout
    for p in processes:
        try:
            p.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
    return [p.poll() for p in processes]


RIG_PROBE = (
    'import rclpy, time\n'
    'rclpy.init()\n'
    "node = rclpy.create_node('fjedr_rig_probe')\n"
    'end = time.monotonic() + 60\n'
    'while time.monotonic() < end:\n'
    '    rclpy.spin_once(node, timeout_sec=0.1)\n'
)


@dataclass
class OutsiderTrial:
    """What a third host that knows the rig's address did, open and then closed."""

    seen_open: bool  # open: it saw a rig-side node of the domain
    firewalls: Dict[str, subprocess.CompletedProcess]  # fjedr-firewall --apply, per side
    codes: Dict[str, Optional[int]]  # closed: each side's exit status
    texts: dict  # closed: {side: (its output, its out folder)}
    said_closed: str  # closed: what the outsider said (`seen /name`, `matched N` lines)
    status: Optional[subprocess.CompletedProcess]  # fjedr-firewall --status on the rig


def outsider_trial(hosts: 'TwoHosts', folder: Path, duration: str = '5') -> OutsiderTrial:
    """A third host wired to the rig, knowing only the rig's address (ROS_STATIC_PEERS), runs a
    node named /fat_controller publishing test/outsider.py's volts. Open, it must see a probe
    node on the rig (so a closed network's silence means something); then fjedr-firewall --apply
    on both sides, each naming the other, and a lock-step run of both sides."""
    from fjedr_ros.launch.experiment import discovery_environment

    hosts.add_outsider()
    outsider_log = Path(folder) / 'outsider.txt'
    outsider_env = {
        'ROS_DOMAIN_ID': DOMAIN,
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'ROS_STATIC_PEERS': hosts.outsider_address['rig'],
    }
    outsider = [sys.executable, str(REPO / 'test' / 'outsider.py'), 'fat_controller', '300']
    hosts.start('outsider', outsider, outsider_env, outsider_log)
    rig_env = {'ROS_DOMAIN_ID': DOMAIN, **discovery_environment('rig', [hosts.address['control']])}
    probe = hosts.start('rig', [sys.executable, '-c', RIG_PROBE], rig_env, Path(folder) / 'p.txt')
    seen_open = wait_for_text(outsider_log, 'seen /fjedr_rig_probe', 60)
    probe.kill()
    probe.wait()
    apply = ('--domain-id', DOMAIN, '--peer', '{peer}', '--apply')
    firewalls = {
        side: hosts.firewall(
            side, *(a.format(peer=hosts.address[hosts.other(side)]) for a in apply)
        )
        for side in ('rig', 'control')
    }
    if not seen_open or any(f.returncode for f in firewalls.values()):
        return OutsiderTrial(seen_open, firewalls, {}, {}, '', None)
    before = len(outsider_log.read_text())
    options = ['--controller', 'fat', '--scenario', 'nominal', '--duration', duration]
    codes, texts = hosts.run_both(folder, options)
    said = outsider_log.read_text()[before:]
    return OutsiderTrial(
        seen_open, firewalls, codes, texts, said, hosts.firewall('rig', '--status')
    )
