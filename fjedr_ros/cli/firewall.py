"""fjedr-firewall: close this machine's ROS domain to every machine but the named peer.

    fjedr-firewall --domain-id 7 --peer control-pc            # print the nftables rule set
    sudo fjedr-firewall --domain-id 7 --peer control-pc --apply
    sudo fjedr-firewall --status                              # the table, its drop counter
    sudo fjedr-firewall --remove

Run it on both machines of a two-machine graph, each naming the other as its fjedr-experiment
--peer does: packets to the domain's RTPS ports from anywhere but loopback and the peers are
dropped (and counted), so a third machine that knows an address never joins the graph
(docs/two_machines.md, "A closed network"). Other traffic and other domains are left as they were.
"""

import argparse
import sys
from typing import List, Optional

from ..launch.closed_network import (
    ClosedNetwork,
    dropped_packets,
    nft,
    removal,
    resolve_peers,
    status,
)
from ..launch.processes import LaunchError


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(prog='fjedr-firewall', description=__doc__.split('\n\n')[0])
    p.add_argument('--domain-id', type=int, help='the ROS domain of the graph (0..232)')
    p.add_argument(
        '--peer', action='append', metavar='HOST', help='the other machine (again for more)'
    )
    act = p.add_mutually_exclusive_group()
    act.add_argument('--apply', action='store_true', help='load the rule set (root)')
    act.add_argument('--remove', action='store_true', help='remove it (root)')
    act.add_argument('--status', action='store_true', help='show it, with its drop counter')
    args = p.parse_args(argv)
    try:
        if args.remove:
            nft(removal())
            print('fjedr-firewall: removed')
            return 0
        if args.status:
            text = status()
            print(text.rstrip() if text else 'fjedr-firewall: not loaded')
            if text:
                print(f'fjedr-firewall: {dropped_packets(text)} foreign RTPS packets dropped')
            return 0
        if args.domain_id is None:
            p.error('--domain-id is needed to close a domain')
        v4, v6 = resolve_peers(args.peer or [])
        rules = ClosedNetwork(args.domain_id, tuple(v4), tuple(v6)).ruleset()
        if not args.apply:
            print(rules, end='')
            return 0
        nft(rules)
        print(
            f'fjedr-firewall: domain {args.domain_id} admits only {", ".join(v4 + v6)} '
            'and this machine'
        )
        return 0
    except LaunchError as exc:
        print(f'fjedr-firewall: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
