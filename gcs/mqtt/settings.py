"""How to reach the broker: `mqtt://[user:pass@]HOST[:PORT]` or `mqtts://...` plus options.

The settings are checked once, here, before a mission starts, so that a typo
in `--mqtt` is a clear usage error and not a back-off loop that retries a
host that will never answer. Everything after that is the bridge's problem,
never the mission's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import unquote, urlsplit

if TYPE_CHECKING:
    import aiomqtt

from gcs.mqtt.errors import MqttSettingsError
from gcs.mqtt.topics import check_prefix

DEFAULT_PORT = 1883
"""The IANA port of MQTT over TCP."""
DEFAULT_TLS_PORT = 8883
"""The IANA port of MQTT over TLS."""
SCHEMES = {"mqtt": False, "mqtts": True}
"""URL scheme -> TLS."""


@dataclass(frozen=True, kw_only=True)
class MqttSettings:
    """Broker address, security and the bridge's bounds (all keyword-only)."""

    host: str
    """Broker host name or IP address."""
    port: int = DEFAULT_PORT
    """Broker TCP port."""
    tls: bool = False
    """Connect with TLS (`mqtts://`); the broker's certificate is verified."""
    ca_path: Path | None = None
    """CA bundle that signed the broker's certificate (None: the system's CAs)."""
    cert_path: Path | None = None
    """Client certificate for mutual TLS (may also hold the key)."""
    key_path: Path | None = None
    """Private key of `cert_path` when it is a separate file."""
    username: str | None = None
    """User name sent in CONNECT."""
    password: str | None = None
    """Password sent in CONNECT (needs `username`)."""
    prefix: str | None = None
    """Topic prefix ending in `/`; None: `swarm/<mission id>/`."""
    client_id: str | None = None
    """MQTT client identifier; None: `gcs-<mission id>-<random>`."""
    protocol_v5: bool = True
    """MQTT 5 (response topic and correlation data on commands); False: 3.1.1."""
    queue_limit: int = 10_000
    """Non-retained messages held while the broker is slow or away; the oldest is dropped."""
    command_limit: int = 64
    """Operator commands held until the next step boundary; more are refused."""
    reconnect_min_s: float = 0.5
    """First reconnect delay; it doubles per failure, with jitter."""
    reconnect_max_s: float = 30.0
    """Cap of the reconnect delay."""
    connect_timeout_s: float = 5.0
    """Bound on the TCP connect and the CONNACK."""
    publish_timeout_s: float = 5.0
    """Bound on one PUBACK; longer means the broker is treated as gone and reconnected."""
    flush_timeout_s: float = 5.0
    """How long closing the bridge may wait for queued messages to reach the broker."""
    keepalive_s: int = 15
    """MQTT keep-alive; the broker publishes the last will after 1.5 times this of silence."""
    control: bool = False
    """Take operator commands from `<prefix>cmd/+` (`--mqtt-control`). Off: the bridge only
    publishes and subscribes to nothing. On, it needs credentials (a user name or a client
    certificate), so that the broker knows who the ground station is and its ACLs can say
    who may command it."""

    def __post_init__(self) -> None:
        if not self.host:
            raise MqttSettingsError("--mqtt: the URL has no host")
        if not 1 <= self.port <= 65535:
            raise MqttSettingsError(f"--mqtt: port must be in 1..65535, got {self.port}")
        self._check_credentials()
        if self.prefix is not None:
            try:
                object.__setattr__(self, "prefix", check_prefix(self.prefix))
            except ValueError as exc:
                raise MqttSettingsError(f"--mqtt-prefix: {exc}") from None
        self._check_limits()

    def _tls_files(self) -> tuple[tuple[str, Path | None], ...]:
        return (
            ("--mqtt-ca", self.ca_path),
            ("--mqtt-cert", self.cert_path),
            ("--mqtt-key", self.key_path),
        )

    def _check_credentials(self) -> None:
        """User name, password, TLS files and what --mqtt-control needs."""
        if self.password is not None and self.username is None:
            raise MqttSettingsError("--mqtt-password: needs a user name")
        if not self.tls:
            for flag, value in self._tls_files():
                if value is not None:
                    raise MqttSettingsError(f"{flag}: needs an mqtts:// URL (TLS)")
        if self.key_path is not None and self.cert_path is None:
            raise MqttSettingsError("--mqtt-key: needs --mqtt-cert")
        if self.control and self.username is None and self.cert_path is None:
            raise MqttSettingsError(
                "--mqtt-control: needs broker credentials (a user name in the URL or "
                "--mqtt-username, or --mqtt-cert): commands from an anonymous broker would "
                "let anyone on it steer the mission (docs/mqtt.md, Security)"
            )
        for flag, path in self._tls_files():
            if path is not None and not path.is_file():
                raise MqttSettingsError(f"{flag}: {path}: no such file")

    def _check_limits(self) -> None:
        """Queue sizes, timeouts and reconnect delays."""
        for name in ("queue_limit", "command_limit", "keepalive_s"):
            if getattr(self, name) < 1:
                raise MqttSettingsError(f"MqttSettings.{name}: must be >= 1")
        for name in (
            "reconnect_min_s",
            "reconnect_max_s",
            "connect_timeout_s",
            "publish_timeout_s",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise MqttSettingsError(f"MqttSettings.{name}: must be > 0, got {value}")
        if not (math.isfinite(self.flush_timeout_s) and self.flush_timeout_s >= 0):
            raise MqttSettingsError("MqttSettings.flush_timeout_s: must be >= 0")
        if self.reconnect_max_s < self.reconnect_min_s:
            raise MqttSettingsError("MqttSettings.reconnect_max_s: must be >= reconnect_min_s")

    @classmethod
    def from_url(cls, url: str, **options: Any) -> MqttSettings:
        """Settings from `mqtt[s]://[user[:pass]@]host[:port]` and keyword options.

        User name and password may come from the URL (percent-encoded) or from
        `username=`/`password=`, not both, so that it is never unclear which
        one was sent.
        """
        parts = urlsplit(url.strip())
        url = _redacted(url.strip(), parts.password)
        scheme = parts.scheme.lower()
        if scheme not in SCHEMES:
            raise MqttSettingsError(
                f"--mqtt {url!r}: expected mqtt://HOST[:PORT] or mqtts://HOST[:PORT]"
            )
        if parts.path not in ("", "/") or parts.query or parts.fragment:
            raise MqttSettingsError(
                f"--mqtt {url!r}: a broker URL has no path, query or fragment"
                " (use --mqtt-prefix for topics)"
            )
        try:
            port = parts.port
        except ValueError:
            raise MqttSettingsError(
                f"--mqtt {url!r}: the port must be a number in 1..65535"
            ) from None
        host = parts.hostname or ""
        if not host:
            raise MqttSettingsError(f"--mqtt {url!r}: the URL has no host")
        tls = SCHEMES[scheme]
        if parts.username is not None:
            if options.get("username") is not None or options.get("password") is not None:
                raise MqttSettingsError(
                    "--mqtt-username/--mqtt-password: the URL already has credentials"
                )
            options["username"] = unquote(parts.username)
            if parts.password is not None:
                options["password"] = unquote(parts.password)
        return cls(
            host=host,
            port=(DEFAULT_TLS_PORT if tls else DEFAULT_PORT) if port is None else port,
            tls=tls,
            **options,
        )

    @property
    def url(self) -> str:
        """The broker's URL without the password, for messages and logs."""
        user = f"{self.username}@" if self.username is not None else ""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{'mqtts' if self.tls else 'mqtt'}://{user}{host}:{self.port}"

    def tls_parameters(self) -> aiomqtt.TLSParameters | None:
        """aiomqtt's TLS parameters (paho's `tls_set`), or None without TLS."""
        import aiomqtt  # here: the options are parsed without loading the client

        if not self.tls:
            return None
        return aiomqtt.TLSParameters(
            ca_certs=str(self.ca_path) if self.ca_path else None,
            certfile=str(self.cert_path) if self.cert_path else None,
            keyfile=str(self.key_path) if self.key_path else None,
        )


def _redacted(url: str, password: str | None) -> str:
    """`url` with its password replaced, for error messages (they end up in logs)."""
    return url if not password else url.replace(f":{password}@", ":***@", 1)
