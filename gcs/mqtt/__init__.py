"""The MQTT bridge: a live mission on a message bus, operator commands back from it.

`aiomqtt` is used here and nowhere else in the project. The ground station
calls `MqttBridge` (publishing never blocks; commands are applied at step
boundaries through `MissionControl`); docs/mqtt.md has the topics, payloads,
commands and the reasons for the QoS and retain choices. The command-line
options are in `gcs.mqtt.options` (not imported here: it pulls in `gcs.cli`).
"""

from typing import TYPE_CHECKING

from gcs.lazy import lazy_attributes

if TYPE_CHECKING:
    from gcs.mqtt.bridge import BridgeStats, MqttBridge
    from gcs.mqtt.commands import (
        COMMAND_NAMES,
        Abort,
        Action,
        AddTargetPrior,
        Command,
        DisableVehicle,
        Pause,
        Resume,
    )
    from gcs.mqtt.control import MissionControl
    from gcs.mqtt.errors import CommandError, MqttBridgeError, MqttSettingsError
    from gcs.mqtt.info import MissionInfo
    from gcs.mqtt.payloads import SCHEMA_VERSION, LinkStatus, MissionStatus
    from gcs.mqtt.records import MissionStep, step_from_log, step_from_result
    from gcs.mqtt.settings import MqttSettings
    from gcs.mqtt.topics import Topics

_HOME = {
    "Abort": "gcs.mqtt.commands",
    "Action": "gcs.mqtt.commands",
    "AddTargetPrior": "gcs.mqtt.commands",
    "BridgeStats": "gcs.mqtt.bridge",
    "COMMAND_NAMES": "gcs.mqtt.commands",
    "Command": "gcs.mqtt.commands",
    "CommandError": "gcs.mqtt.errors",
    "DisableVehicle": "gcs.mqtt.commands",
    "LinkStatus": "gcs.mqtt.payloads",
    "MissionControl": "gcs.mqtt.control",
    "MissionInfo": "gcs.mqtt.info",
    "MissionStatus": "gcs.mqtt.payloads",
    "MissionStep": "gcs.mqtt.records",
    "MqttBridge": "gcs.mqtt.bridge",
    "MqttBridgeError": "gcs.mqtt.errors",
    "MqttSettings": "gcs.mqtt.settings",
    "MqttSettingsError": "gcs.mqtt.errors",
    "Pause": "gcs.mqtt.commands",
    "Resume": "gcs.mqtt.commands",
    "SCHEMA_VERSION": "gcs.mqtt.payloads",
    "Topics": "gcs.mqtt.topics",
    "step_from_log": "gcs.mqtt.records",
    "step_from_result": "gcs.mqtt.records",
}
"""Where each name lives: imported on first use (PEP 562), so that `gcs.mqtt.options`
and `gcs.mqtt.settings` load without the client (aiomqtt) for a run without --mqtt."""


__getattr__ = lazy_attributes(__name__, _HOME)


__all__ = [
    "COMMAND_NAMES",
    "SCHEMA_VERSION",
    "Abort",
    "Action",
    "AddTargetPrior",
    "BridgeStats",
    "Command",
    "CommandError",
    "DisableVehicle",
    "LinkStatus",
    "MissionControl",
    "MissionInfo",
    "MissionStatus",
    "MissionStep",
    "MqttBridge",
    "MqttBridgeError",
    "MqttSettings",
    "MqttSettingsError",
    "Pause",
    "Resume",
    "Topics",
    "step_from_log",
    "step_from_result",
]
