"""Hand URLs: defaults, accepted forms, and errors that show the accepted forms."""

import contextlib

import pytest
from hypothesis import given
from hypothesis import strategies as st

from host_sdk.errors import InvalidUrl
from host_sdk.transports import DEFAULT_BAUD, DEFAULT_TCP_PORT, parse_url, transport_class


def test_tcp_defaults_to_port_2020() -> None:
    u = parse_url("tcp://192.168.1.20")
    assert (u.scheme, u.target, u.port) == ("tcp", "192.168.1.20", 2020)
    assert DEFAULT_TCP_PORT == 2020
    assert str(u) == "tcp://192.168.1.20:2020"


def test_tcp_explicit_port_and_timeout() -> None:
    u = parse_url("tcp://localhost:3030?timeout=0.5")
    assert (u.target, u.port, u.timeout_s) == ("localhost", 3030, 0.5)


def test_serial_url_and_plain_path_default_to_2_mbaud() -> None:
    a = parse_url("serial:///dev/ttyACM0")
    b = parse_url("/dev/ttyACM0")
    assert a == b
    assert (a.scheme, a.target, a.baud) == ("serial", "/dev/ttyACM0", 2_000_000)
    assert DEFAULT_BAUD == 2_000_000


def test_serial_baud_option() -> None:
    assert parse_url("serial:///dev/ttyUSB1?baud=115200").baud == 115200
    assert parse_url("/tmp/x.pty?baud=9600").baud == 9600


def test_windows_com_port_is_serial() -> None:
    assert parse_url("COM3").scheme == "serial"
    assert parse_url("serial://COM4").target == "COM4"


def test_loop_url() -> None:
    assert parse_url("loop://").scheme == "loop"


@pytest.mark.parametrize(
    ("url", "hint"),
    [
        ("", "empty"),
        ("http://hand", "no transport"),
        ("tcp://", "no host"),
        ("tcp://h:99999", "port"),
        ("tcp://h:2020/x", "no path"),
        ("serial:///dev/ttyACM0?baud=fast", "baud"),
        ("serial:///dev/ttyACM0?speed=1", "unknown option speed"),
        ("tcp://h?baud=1", "unknown option baud"),
        ("127.0.0.1:2020", "did you mean tcp://127.0.0.1:2020"),
        ("tcp://h?timeout=-1", "positive"),
    ],
)
def test_bad_urls_say_why_and_list_accepted_forms(url: str, hint: str) -> None:
    with pytest.raises(InvalidUrl) as exc:
        transport_class(parse_url(url).scheme)
    assert hint in str(exc.value)
    assert "tcp://HOST[:PORT]" in str(exc.value)
    assert isinstance(exc.value, ValueError)


@given(st.text(max_size=40))
def test_parse_url_never_raises_anything_but_invalid_url(text: str) -> None:
    with contextlib.suppress(InvalidUrl):
        parse_url(text)


@given(
    st.from_regex(r"[a-z][a-z0-9\-]{0,20}(\.[a-z0-9\-]{1,10}){0,3}", fullmatch=True),
    st.integers(1, 65535),
)
def test_tcp_urls_round_trip(host: str, port: int) -> None:
    u = parse_url(f"tcp://{host}:{port}")
    assert (u.target, u.port) == (host, port)
    assert parse_url(str(u)) == u
