"""``dorahand network``: read or set the hand's Ethernet settings."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli import CliError
from host_sdk.cli.subcommands._common import add_take_over, connect, user_errors


def add_subparser(subparsers: Any) -> None:
    """Register ``network``."""
    p = subparsers.add_parser(
        "network",
        help="read or set the hand's IP address, netmask and gateway",
        description="Without options, print the hand's Ethernet settings (TCP port 2020). With "
        "--ip and --netmask (and --gateway), set them; --reset restores the factory settings.",
    )
    p.add_argument("--ip")
    p.add_argument("--netmask")
    p.add_argument("--gateway", default="0.0.0.0", help="default: none (0.0.0.0)")
    p.add_argument("--reset", action="store_true", help="restore the factory settings")
    add_take_over(p)
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Print or set the settings."""
    if args.reset and args.ip:
        raise CliError("give --reset or --ip/--netmask, not both")
    if bool(args.ip) != bool(args.netmask):
        raise CliError("setting the network needs both --ip and --netmask")
    with connect(args, watch=not (args.reset or args.ip)) as hand:
        if args.reset:
            hand.reset_network()
        elif args.ip:
            hand.set_network(args.ip, args.netmask, args.gateway)
            print(f"the hand will answer on tcp://{args.ip}:2020")
        else:
            net = hand.network()
            print(f"ip {net.ip}  netmask {net.netmask}  gateway {net.gateway}")
    return 0
