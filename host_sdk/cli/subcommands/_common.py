"""Helpers shared by the hand subcommands of ``dorahand`` (not a subcommand: leading underscore).

SDK errors (:class:`~host_sdk.errors.DoraHandError`) become :class:`~host_sdk.cli.CliError`, so a
user mistake or a refusal by the hand ends as one line and a non-zero exit status.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
from collections.abc import Callable, Iterable
from typing import Any, Literal

from host_sdk.cli import DEFAULT_URL_ENV, CliError
from host_sdk.errors import DoraHandError, LeaseError
from host_sdk.hand import Hand, default_client_name

CLIENT_PROGRAM = "dorahand"
"""The program part of the CLI's client name (``dorahand@host:pid``, see default_client_name)."""

Handler = Callable[[argparse.Namespace], int]


def user_errors(fn: Handler) -> Handler:
    """Turn SDK errors raised by a handler into one-line CLI errors (exit status 1)."""

    @functools.wraps(fn)
    def wrapper(args: argparse.Namespace) -> int:
        try:
            return fn(args)
        except DoraHandError as exc:
            raise CliError(str(exc)) from exc

    return wrapper


def add_take_over(p: argparse.ArgumentParser) -> None:
    """``--take-over``: take control from another client instead of failing."""
    p.add_argument(
        "--take-over",
        action="store_true",
        help="take the control lease from another client that holds it",
    )


def connect(args: argparse.Namespace, *, watch: bool = False) -> Hand:
    """Connect to ``--url``; commanding subcommands take the lease (``--take-over`` forces it)."""
    url = getattr(args, "url", None)
    if not url:
        raise CliError(
            "no hand given: pass --url tcp://HOST[:PORT] or a device path, "
            f"or set ${DEFAULT_URL_ENV}"
        )
    control: Literal["acquire", "watch", "take_over"] = "watch" if watch else "acquire"
    if getattr(args, "take_over", False):
        control = "take_over"
    try:
        return Hand.connect(url, control=control, client_name=default_client_name(CLIENT_PROGRAM))
    except LeaseError as exc:
        who = f"'{exc.holder}'" if exc.holder else "another client"
        raise CliError(
            f"{who} controls the hand; add --take-over to take control from it "
            "(versions, state, monitor and record only watch and need no control)"
        ) from exc
    except DoraHandError as exc:
        raise CliError(str(exc)) from exc


def parse_assignments(items: Iterable[str], what: str) -> dict[str, float]:
    """``["L0=30", "finger_left_front_joint=10"]`` → ``{"L0": 30.0, ...}``.

    :raises CliError: an item without ``=`` or with a value that is not a number.
    """
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise CliError(f"expected NAME=VALUE for {what}, got {item!r}")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise CliError(f"{what} {name}: {value!r} is not a number") from None
    if not out:
        raise CliError(f"no {what} given (NAME=VALUE …)")
    return out


def print_json(obj: Any) -> None:
    """One JSON object on stdout (NaN as null)."""
    print(json.dumps(_nan_to_none(obj), indent=2, sort_keys=False))
    sys.stdout.flush()


def _nan_to_none(obj: Any) -> Any:
    if isinstance(obj, float) and math.isnan(obj):
        return None
    if isinstance(obj, dict):
        return {k: _nan_to_none(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_nan_to_none(v) for v in obj]
    return obj
