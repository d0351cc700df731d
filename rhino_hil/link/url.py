"""Device URLs, parsed once (DESIGN section 3).

A device is named by a URL whose scheme picks the transport from the registry of
:mod:`rhino_hil.link.transport`: a port path (``/dev/ttyACM0``), ``serial:///dev/ttyACM0?baud=2000000``,
``spawn:?scene=table&seed=1&lockstep=1``, ``sim:?scene=free``, ``spy:<url>``, or any URL of
pyserial's own handlers (``socket://host:port``, ``rfc2217://host:port``, ``loop://``).
:class:`DeviceURL` is the one parser: the transports, the pendant (which restarts a spawned
device with another scene) and the CLI all use it, so no module splits URLs by hand.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from urllib.parse import parse_qsl, urlencode

from rhino_hil.errors import TransportError

__all__ = ["TRUE_WORDS", "DeviceURL", "flag"]

TRUE_WORDS = ("1", "true", "yes", "on", "")
"""Values that switch a flag on; a flag given without a value (``?lockstep``) is on."""
FALSE_WORDS = ("0", "false", "no", "off")
"""Values that switch a flag off."""

_SCHEME = re.compile(r"^([A-Za-z][A-Za-z0-9+.-]*):")


def flag(value: str, *, key: str, url: str) -> bool:
    """A URL flag as a bool; anything but the true and false words is an error (``lockstep=maybe``)."""
    word = value.strip().lower()
    if word in TRUE_WORDS:
        return True
    if word in FALSE_WORDS:
        return False
    raise TransportError(f"{url}: {key}={value!r} is not a flag (use 1/0, true/false, yes/no, on/off)")


@dataclass(frozen=True, slots=True)
class DeviceURL:
    """A device URL split into its scheme, the part before the query, and the query.

    Attributes
    ----------
    text
        The URL as given.
    scheme
        ``"spawn"``, ``"sim"``, ``"spy"``, ``"serial"``, a pyserial scheme (``"socket"``), or
        ``""`` for a bare port path.
    target
        What follows the scheme (``//`` stripped for ``serial://``), before ``?``: a port path,
        a ``host:port``, or the inner URL of ``spy:``.
    params
        The query, in order; a key given twice is an error (it would silently take the last).
    """

    text: str
    scheme: str
    target: str
    params: dict[str, str] = field(default_factory=dict)

    @classmethod
    def parse(cls, text: str) -> DeviceURL:
        """Split ``text``; raise :class:`~rhino_hil.errors.TransportError` on an empty URL or a repeated key."""
        if not text or not text.strip():
            raise TransportError("empty device URL")
        m = _SCHEME.match(text)
        scheme = m.group(1).lower() if m and len(m.group(1)) > 1 else ""  # "C:" is no scheme; nor is a path
        rest = text[m.end() :] if m is not None and scheme else text
        if scheme == "spy":
            inner, params = _split_query(rest, text)
            return cls(text, scheme, inner, params)
        if scheme == "serial" and rest.startswith("//"):
            rest = rest[2:]
        target, params = _split_query(rest, text)
        return cls(text, scheme, target, params)

    def with_params(self, **params: str) -> DeviceURL:
        """This URL with some query parameters replaced or added (keeps their order otherwise)."""
        merged = dict(self.params)
        merged.update(params)
        return DeviceURL.parse(self._head() + ("?" + urlencode(merged) if merged else ""))

    def without(self, *keys: str) -> DeviceURL:
        """This URL with the query parameters ``keys`` removed."""
        kept = {k: v for k, v in self.params.items() if k not in keys}
        return DeviceURL.parse(self._head() + ("?" + urlencode(kept) if kept else ""))

    def _head(self) -> str:
        head, _, _ = self.text.partition("?")
        return head

    def __str__(self) -> str:
        return self.text


def _split_query(rest: str, url: str) -> tuple[str, dict[str, str]]:
    path, _, query = rest.partition("?")
    pairs = parse_qsl(query, keep_blank_values=True)
    params: dict[str, str] = {}
    for key, value in pairs:
        if key in params:
            raise TransportError(f"{url}: option {key!r} is given twice")
        params[key] = value
    return path, params
