"""`--mqtt` and its companion options, shared by `gcs simulate` and `gcs serve`.

One definition so that both commands spell and check the options the same
way; a bad value is a `UsageError` (exit code 2, one line naming the option)
before any mission starts.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gcs.cli.common import fail_usage
from gcs.mqtt.errors import MqttSettingsError
from gcs.mqtt.settings import MqttSettings


def add_mqtt_options(p: argparse.ArgumentParser) -> argparse._ArgumentGroup:
    """--mqtt URL, --mqtt-prefix, --mqtt-ca, --mqtt-cert, --mqtt-key, --mqtt-username/-password."""
    g = p.add_argument_group("MQTT bridge (docs/mqtt.md)")
    g.add_argument(
        "--mqtt",
        metavar="URL",
        help="publish the mission to a broker and take commands from it:"
        " mqtt://[USER:PASS@]HOST[:PORT] (1883) or mqtts://... (TLS, 8883)",
    )
    g.add_argument(
        "--mqtt-prefix",
        metavar="PREFIX",
        help="topic prefix (default: swarm/<mission id>/)",
    )
    g.add_argument("--mqtt-ca", metavar="PATH", type=Path, help="CA bundle for mqtts://")
    g.add_argument("--mqtt-cert", metavar="PATH", type=Path, help="client certificate for mqtts://")
    g.add_argument(
        "--mqtt-key", metavar="PATH", type=Path, help="client key, if not in --mqtt-cert"
    )
    g.add_argument("--mqtt-username", metavar="USER", help="user name (or in the URL)")
    g.add_argument(
        "--mqtt-password",
        metavar="PASS",
        help="password (or in the URL; either way other local users can see it in ps)",
    )
    g.add_argument(
        "--mqtt-control",
        action="store_true",
        help="take operator commands from <prefix>cmd/+ (off: publish only); needs broker "
        "credentials",
    )
    return g


def mqtt_settings_from_args(args: argparse.Namespace) -> MqttSettings | None:
    """The settings the options describe, None without --mqtt; raises UsageError."""
    companions = {
        "--mqtt-prefix": args.mqtt_prefix,
        "--mqtt-ca": args.mqtt_ca,
        "--mqtt-cert": args.mqtt_cert,
        "--mqtt-key": args.mqtt_key,
        "--mqtt-username": args.mqtt_username,
        "--mqtt-password": args.mqtt_password,
        "--mqtt-control": args.mqtt_control or None,
    }
    if args.mqtt is None:
        given = [flag for flag, value in companions.items() if value is not None]
        if given:
            fail_usage(f"{given[0]}: needs --mqtt URL")
        return None
    try:
        return MqttSettings.from_url(
            args.mqtt,
            prefix=args.mqtt_prefix,
            ca_path=args.mqtt_ca,
            cert_path=args.mqtt_cert,
            key_path=args.mqtt_key,
            username=args.mqtt_username,
            password=args.mqtt_password,
            control=args.mqtt_control,
        )
    except MqttSettingsError as exc:
        fail_usage(str(exc))
