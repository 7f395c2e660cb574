"""The lab network closed to a two-machine graph (docs/two_machines.md, "A closed network").

With `--peer`, each side finds the other by its address (ROS_STATIC_PEERS), but DDS discovery
takes any participant that announces itself: a third machine that knows the rig's address joins
the graph, and a controller there under the allowed name can be pinned as the one that drives
(it was, before this: 906 of 2,501 samples). Fast DDS has no list of the participants it admits
short of DDS-Security, so the closing is the host's: an nftables table that, on each side, drops
every packet to the domain's RTPS ports that does not come from loopback or a named peer.

The ports are the RTPS specification's well-known ones (section 9.6.1.1, with Fast DDS's
defaults PB = 7400, DG = 250, PG = 2, d0..d3 = 0, 10, 1, 11): a domain d owns
7400 + 250 d .. 7400 + 250 d + 249, its discovery and data, multicast and unicast, for every
participant id that fits. What goes to other ports (ssh, another domain) is left as it was.
"""

import ipaddress
import socket
from dataclasses import dataclass
from typing import List, Sequence, Tuple

from .processes import LaunchError

__all__ = [
    'ClosedNetwork',
    'TABLE',
    'dropped_packets',
    'nft',
    'removal',
    'resolve_peers',
    'rtps_ports',
    'status',
]

TABLE = 'fjedr_ros_closed'  # inet family; one per host, replaced whole by each apply
PORT_BASE, DOMAIN_GAIN, PORTS_PER_DOMAIN = 7400, 250, 250
MAX_DOMAIN = 232  # ROS 2's: the last whose first ports fit below 65536


def rtps_ports(domain: int) -> Tuple[int, int]:
    """The first and last UDP port of ROS domain `domain`'s RTPS traffic.

    Raises:
        LaunchError: the domain is not 0..232.
    """
    if not 0 <= domain <= MAX_DOMAIN:
        raise LaunchError(f'--domain-id must be 0..{MAX_DOMAIN}, not {domain}')
    first = PORT_BASE + DOMAIN_GAIN * domain
    return first, min(first + PORTS_PER_DOMAIN - 1, 65535)  # the top domains have fewer ids


def resolve_peers(peers: Sequence[str]) -> Tuple[List[str], List[str]]:
    """Each peer (a host name or an address, as --peer takes it) as its IPv4 and IPv6 addresses,
    resolved once: the rule set holds addresses, so a name that moves needs the rules again.

    Raises:
        LaunchError: no peer, or one that does not resolve (named).
    """
    if not peers:
        raise LaunchError('--peer: a closed network needs the other machine, by name or address')
    v4: List[str] = []
    v6: List[str] = []
    for peer in peers:
        try:
            found = socket.getaddrinfo(peer, None, type=socket.SOCK_DGRAM)
        except socket.gaierror as exc:
            raise LaunchError(f'--peer {peer}: cannot resolve it ({exc.strerror})') from None
        for family, *_, address in found:
            text = str(ipaddress.ip_address(address[0]))
            bucket = v4 if family == socket.AF_INET else v6
            if text not in bucket:
                bucket.append(text)
    return v4, v6


@dataclass(frozen=True)
class ClosedNetwork:
    """The rule set of one side: the domain's RTPS ports admit loopback and the peers only."""

    domain: int
    peers_v4: Tuple[str, ...]
    peers_v6: Tuple[str, ...] = ()

    def ruleset(self) -> str:
        """nftables text for `nft -f -`: the table replaced whole in one transaction (applied
        twice it is the same), foreign packets to the ports counted as they are dropped."""
        first, last = rtps_ports(self.domain)
        lines = [
            f'table inet {TABLE}',  # made if missing, so that the delete below always works
            f'delete table inet {TABLE}',
            f'table inet {TABLE} {{',
        ]
        for name, kind, addresses in (
            ('peers_v4', 'ipv4_addr', self.peers_v4),
            ('peers_v6', 'ipv6_addr', self.peers_v6),
        ):
            elements = f' elements = {{ {", ".join(addresses)} }}' if addresses else ''
            lines.append(f'  set {name} {{ type {kind};{elements} }}')
        lines += [
            '  chain input {',
            '    type filter hook input priority filter; policy accept;',
            '    iif "lo" accept',
            '    ip saddr @peers_v4 accept',
            '    ip6 saddr @peers_v6 accept',
            '    meta l4proto != udp accept',
            f'    udp dport != {first}-{last} accept',
            # (a foreign UDP fragment after the first has no port to judge: dropped too)
            '    counter drop comment "RTPS from a machine not named by --peer"',
            '  }',
            '}',
        ]
        return '\n'.join(lines) + '\n'


def removal() -> str:
    """nftables text that removes the table (and nothing if it is not there)."""
    return f'table inet {TABLE}\ndelete table inet {TABLE}\n'


def dropped_packets(listing: str) -> int:
    """The drop rule's packet count in `nft list table inet fjedr_ros_closed`'s text."""
    words = listing.split()
    for i, word in enumerate(words[:-1]):
        if word == 'packets' and words[i + 1].isdigit():
            return int(words[i + 1])
    return 0


def nft(text: str = '', *args: str) -> str:
    """`nft -f -` with `text` (or `nft ARGS` without): its output.

    Raises:
        LaunchError: no nft (Debian package nftables), not root, or nft refused the text (its
            message).
    """
    import shutil
    import subprocess

    if shutil.which('nft') is None:
        raise LaunchError('no `nft` command here: install Debian package nftables')
    argv = ['nft', *args] if args else ['nft', '-f', '-']
    p = subprocess.run(argv, input=text, capture_output=True, text=True)
    if p.returncode != 0:
        said = p.stderr.strip() or p.stdout.strip()
        hint = ' (the firewall needs root)' if 'ermission' in said else ''
        raise LaunchError(f'{" ".join(argv)}: {said}{hint}')
    return p.stdout


def status() -> str:
    """The table as nft lists it (with the drop counter), or '' when it is not loaded."""
    try:
        return nft('', 'list', 'table', 'inet', TABLE)
    except LaunchError as exc:
        if 'No such file or directory' in str(exc):
            return ''
        raise
