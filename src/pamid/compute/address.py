"""The address of a Dask scheduler, checked before anything connects to it.

:func:`check_address` accepts ``tcp://HOST:PORT`` and ``tls://HOST:PORT`` (HOST a host
name, an IPv4 address or a bracketed IPv6 address ``[::1]``) and refuses everything else
with a :class:`ValueError` whose message says what is wrong and what to write instead:
a missing or non-numeric port, an unbalanced ``[``, a path or query, a scheme pamid cannot
use (``inproc://`` is a scheduler inside another process's memory, ``ucx://`` needs UCX),
a host name that DNS would refuse (too long, empty labels), spaces or control characters.
The check is pure text: it imports nothing of Dask and opens no connection.
"""

from __future__ import annotations

import ipaddress
import re

from pamid.errors import shown

__all__ = ["SCHEMES", "check_address", "MAX_ADDRESS_CHARS"]

#: the schemes pamid connects with
SCHEMES = ("tcp", "tls")
#: the longest address accepted (a host name is at most 253 characters)
MAX_ADDRESS_CHARS = 300

_LABEL = re.compile(r"[A-Za-z0-9_](?:[A-Za-z0-9_-]{0,61}[A-Za-z0-9_])?")
_EXAMPLE = "e.g. tcp://127.0.0.1:8786 or tcp://[::1]:8786"


def _port(text: str, address: str) -> int:
    if not text:
        raise ValueError(f"{shown(address)} has no port: give tcp://HOST:PORT ({_EXAMPLE})")
    if not text.isascii() or not text.isdigit() or len(text) > 5 or not 1 <= int(text) <= 65535:
        raise ValueError(f"{shown(address)}: the port {shown(text)} is not a number from 1 to 65535 ({_EXAMPLE})")
    return int(text)


def _host(text: str, address: str) -> str:
    if not text:
        raise ValueError(f"{shown(address)} has no host: give tcp://HOST:PORT ({_EXAMPLE})")
    if len(text) > 253:
        raise ValueError(f"the host of the address is {len(text):,} characters long, more than a host name's 253")
    if not text.isascii():
        raise ValueError(f"the host {shown(text)} is not ASCII: give its IDNA (xn--) form or its IP address")
    labels = text.removesuffix(".").split(".")
    if all(label.isdigit() for label in labels):
        try:
            ipaddress.IPv4Address(text)
        except ValueError:
            raise ValueError(f"the host {shown(text)} is not an IPv4 address ({_EXAMPLE})") from None
        return text
    if not all(_LABEL.fullmatch(label) for label in labels):
        raise ValueError(
            f"the host {shown(text)} is not a host name (letters, digits, - and _ in dot-separated "
            f"labels of 1 to 63 characters) nor an IP address ({_EXAMPLE})"
        )
    return text


def check_address(address: str) -> str:
    """``address`` if it is a scheduler address pamid can connect to, its scheme in lower case.

    Parameters
    ----------
    address : str
        ``tcp://HOST:PORT`` or ``tls://HOST:PORT``; an IPv6 host in brackets.

    Returns
    -------
    str
        The address as given, the scheme in lower case.

    Raises
    ------
    ValueError
        One line that says what is wrong and shows a correct address; the user's text is
        quoted with control characters escaped and cut to a few dozen characters.
    """
    if not isinstance(address, str):
        raise ValueError(f"the scheduler address must be text like tcp://HOST:8786, got {shown(address)}")
    if len(address) > MAX_ADDRESS_CHARS:
        raise ValueError(
            f"the address is {len(address):,} characters long: the host is at most 253 characters ({_EXAMPLE})"
        )
    if any(c.isspace() or not c.isprintable() for c in address):
        raise ValueError(f"{shown(address)} contains a space or a control character ({_EXAMPLE})")
    scheme, sep, rest = address.partition("://")
    scheme = scheme.lower()
    if not sep:
        raise ValueError(f"{shown(address)} has no scheme: give tcp://HOST:PORT or tls://HOST:PORT ({_EXAMPLE})")
    if scheme == "inproc":
        raise ValueError(
            "an inproc:// address is a scheduler inside another Python process, which pamid cannot reach: "
            f"give the tcp:// address of a running `dask scheduler` ({_EXAMPLE})"
        )
    if scheme == "ucx":
        raise ValueError(
            "the ucx:// scheme (UCX networking) is not supported by pamid: give the scheduler's tcp:// "
            f"or tls:// address ({_EXAMPLE})"
        )
    if scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {shown(scheme)}: give tcp://HOST:PORT or tls://HOST:PORT ({_EXAMPLE})")
    if any(c in rest for c in "/?#@"):
        raise ValueError(f"{shown(address)} has a path, query or user part: give only {scheme}://HOST:PORT")
    if rest.startswith("["):
        inside, closed, tail = rest[1:].partition("]")
        if not closed:
            raise ValueError(f"{shown(address)}: the [ of an IPv6 host is not closed ({_EXAMPLE})")
        try:
            ipaddress.IPv6Address(inside)
        except ValueError:
            raise ValueError(f"{shown(address)}: {shown(inside)} in [ ] is not an IPv6 address") from None
        if not tail.startswith(":"):
            raise ValueError(f"{shown(address)} has no port after the IPv6 host: give {scheme}://[{inside}]:PORT")
        _port(tail[1:], address)
        return f"{scheme}://{rest}"
    if "]" in rest:
        raise ValueError(f"{shown(address)}: a ] without its [ ({_EXAMPLE})")
    if rest.count(":") > 1:
        raise ValueError(f"{shown(address)}: an IPv6 host needs brackets, e.g. {scheme}://[::1]:8786")
    host, colon, port = rest.partition(":")
    if not colon:
        raise ValueError(f"{shown(address)} has no port: give {scheme}://HOST:PORT ({_EXAMPLE})")
    _port(port, address)
    _host(host, address)
    return f"{scheme}://{rest}"
