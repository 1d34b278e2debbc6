"""Who may use the app: loopback binding, the access token and the annotator's name.

The app binds to loopback by default. There, reading (the page, queries, clips) is open to the
local machine, requests must name a loopback host (``Host`` header; this stops DNS rebinding) and
the page carries the token that every POST must send. On any other address every ``/api`` request
needs the token too: in the ``X-Label-Token`` header (the page reads it once from the URL fragment
``#token=...``, which browsers never send to a server) or, for reads such as the video elements, in
the HttpOnly, SameSite=Strict cookie the app sets after a request with the header. Answers
(POSTs) accept the header only, so another site cannot post with the cookie.
"""

from __future__ import annotations

import ipaddress
import re
import secrets

#: Header that carries the token.
TOKEN_HEADER = "X-Label-Token"
#: Cookie that carries the token for reads.
TOKEN_COOKIE = "sb3_skip_label_token"
#: Annotator names: a letter or digit, then up to 63 letters, digits, spaces or ``_ . @ -``.
ANNOTATOR_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9 _.@-]{0,63}$"
_ANNOTATOR = re.compile(ANNOTATOR_PATTERN)
_TOKEN = re.compile(r"^[A-Za-z0-9_-]{16,128}$")
#: Host names that mean this machine.
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")


def is_loopback(host: str) -> bool:
    """Whether a bind address or host name is this machine only (``127.0.0.0/8``, ``::1``, ``localhost``)."""
    host = host.strip().strip("[]").lower()
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def host_name(header: str) -> str:
    """The host of a ``Host`` header without its port (``[::1]:8000`` -> ``::1``)."""
    header = header.strip().lower()
    if header.startswith("["):
        return header[1:].split("]", 1)[0]
    return header.rsplit(":", 1)[0] if header.count(":") == 1 else header


def new_token() -> str:
    """A fresh random token (32 URL-safe characters)."""
    return secrets.token_urlsafe(24)


def check_token_format(token: str) -> str:
    """A token given by the user: 16-128 letters, digits, ``-`` or ``_``."""
    if not _TOKEN.fullmatch(token):
        raise ValueError("The token must be 16-128 characters of letters, digits, '-' or '_'.")
    return token


def token_matches(given: str | None, expected: str) -> bool:
    """Constant-time comparison of a presented token with the app's."""
    return given is not None and secrets.compare_digest(given.encode(), expected.encode())


def check_annotator(name: str) -> str:
    """A valid annotator name (trimmed), else ValueError saying what is allowed."""
    name = name.strip()
    if not _ANNOTATOR.fullmatch(name):
        raise ValueError(
            "The annotator name must be 1-64 characters: letters, digits, spaces, '_', '.', '@' or '-', "
            "starting with a letter or digit."
        )
    return name
