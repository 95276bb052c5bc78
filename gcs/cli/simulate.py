"""`gcs simulate`: one in-process run of a mission."""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import sys
from typing import Any

from gcs.cli.commands import COMMANDS
from gcs.cli.common import add_scenario_options, fail_usage, planner_option, scenario_from_args
from gcs.cli.replay import bind_web_option, serve_history
from gcs.mqtt.options import add_mqtt_options, mqtt_settings_from_args
from gcs.mqtt.settings import MqttSettings
from gcs.result import RunResult, human_summary
from gcs.sim import simulate
from gcs.web.options import add_web_options
from protocol.states import Planner

REPLAY_STEP_S = 0.1
"""Default pace of the --mqtt replay: slow enough to watch, 25 s for the paper's 250 steps."""


def add_parser(sub: Any) -> None:
    """Register `simulate`."""
    p = sub.add_parser(
        "simulate",
        help=COMMANDS["simulate"].help,
        description="Fly a scenario in process with one planner and print a summary.",
    )
    add_scenario_options(p)
    p.add_argument(
        "--planner",
        type=planner_option,
        choices=list(Planner),
        default="hl-apf",
        help="iapf (onboard only), hl-apf (IAPF + cloud server), hapf-aco (baseline), "
        "horizon (ours: receding-horizon search + matching cloud server, docs/planners.md)",
    )
    p.add_argument("--plot", metavar="PATH", help="write a Fig. 4-style trajectory picture (PNG)")
    p.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object on stdout (wall time goes to stderr)",
    )
    g = add_mqtt_options(p)
    g.add_argument(
        "--mqtt-step-s",
        type=float,
        metavar="SECONDS",
        help="with --mqtt: the finished run is replayed to the broker one step every SECONDS"
        f" (default: {REPLAY_STEP_S}), taking pause/resume/abort at step boundaries",
    )
    add_web_options(p)
    p.set_defaults(func=run)


def publish_run(result: RunResult, settings: MqttSettings, step_s: float) -> None:
    """Replay the finished run to the broker (the printed summary does not depend on it)."""
    from gcs.mqtt.replay import replay_over_mqtt  # aiomqtt: imported only with --mqtt

    outcome = asyncio.run(replay_over_mqtt(result, settings, step_s=step_s))
    st = outcome.stats
    how = (
        f"aborted by an operator after step {outcome.last_step}"
        if outcome.aborted is not None
        else f"steps 0..{outcome.last_step}"
    )
    print(
        f"mqtt: {settings.url} {outcome.topics_prefix}#: {how}; {st.published} messages sent,"
        f" {st.dropped} dropped, {st.pending} undelivered, {st.connections} connection(s)",
        file=sys.stderr,
    )


def run(args: argparse.Namespace) -> int:
    """Execute `gcs simulate`."""
    scenario = scenario_from_args(args)
    settings = mqtt_settings_from_args(args)
    step_s = REPLAY_STEP_S if args.mqtt_step_s is None else args.mqtt_step_s
    if settings is None and args.mqtt_step_s is not None:
        fail_usage("--mqtt-step-s: needs --mqtt URL")
    if not (math.isfinite(step_s) and step_s >= 0):
        fail_usage(f"--mqtt-step-s: must be >= 0, got {step_s}")
    if args.plot is not None:
        from gcs.plot import plot_problem

        problem = plot_problem(args.plot)
        if problem is not None:  # said now, not after the run
            fail_usage(f"--plot {args.plot}: {problem}")
    sock = bind_web_option(args)
    recorder = None
    if sock is not None:
        from gcs.web.replay import Recorder

        recorder = Recorder()
    result = simulate(
        scenario, args.planner, args.seed, on_step=None if recorder is None else recorder.on_step
    )
    if settings is not None:
        publish_run(result, settings, step_s)
    if args.json:
        print(json.dumps(result.summary(), sort_keys=True), flush=True)
    else:
        print(human_summary(result), flush=True)
    print(f"wall time {result.wall_time_s:.2f} s", file=sys.stderr)
    if args.plot:
        from gcs.plot import plot_run

        out = plot_run(result, args.plot)
        print(f"wrote {out}", file=sys.stderr)
    if recorder is not None and sock is not None:
        from gcs.web.replay import history_from_simulation

        history = history_from_simulation(recorder, result)
        return serve_history(history, args, sock, "gcs simulate")
    return 0
