"""`gcs serve --web`: the page around a served mission, from before discovery to its end.

The server is up before the UDP port opens, so an operator sees the vehicles
arrive; each step goes to the pages through `WebObserver`; at the end the
summary (or the abort's reason) is the last update, which every page gets
before the server closes (for at most a few seconds). With `--web-linger S`
the finished mission stays on the page for S seconds more, after the records
are written and the summary is printed.
"""

from __future__ import annotations

import contextlib
import logging
import secrets
import socket
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass

from gcs.mqtt.info import MissionInfo
from gcs.server.records import summary_record
from gcs.server.serve import ServeOutcome
from gcs.web.control import WebControl
from gcs.web.frames import mission_record, partition_record
from gcs.web.history import MissionHistory
from gcs.web.observer import WebObserver
from gcs.web.options import WebSettings

_log = logging.getLogger("gcs.server")


@dataclass(kw_only=True)
class LivePage:
    """The page of one served mission."""

    history: MissionHistory
    observer: WebObserver
    settings: WebSettings
    report: Callable[[ServeOutcome], None]
    """Writes the records and prints the summary (called here before lingering)."""

    def aborted(self, reason: str) -> None:
        """The mission was aborted: the pages say so."""
        if self.observer.control is not None:
            self.observer.control.end()
        self.history.finish(None, status="aborted", reason=reason)

    async def finished(self, outcome: ServeOutcome) -> None:
        """The mission was flown: its summary to the pages; linger if asked."""
        if self.observer.control is not None:
            self.observer.control.end()
        self.history.finish(summary_record(outcome))
        if self.settings.linger_s > 0:
            from gcs.web.standalone import until_stopped

            self.report(outcome)
            _log.info(
                "the finished mission stays on the web page for %g s (Ctrl-C ends it sooner)",
                self.settings.linger_s,
            )
            await until_stopped(self.settings.linger_s)


class LiveWeb:
    """What `gcs serve` needs to put a page around its mission."""

    def __init__(
        self, settings: WebSettings, sock: socket.socket, report: Callable[[ServeOutcome], None]
    ) -> None:
        self.settings = settings
        self.sock = sock
        self.report = report

    @contextlib.asynccontextmanager
    async def page(self, info: MissionInfo) -> AsyncIterator[LivePage]:
        """Serve the page for the mission `info` describes."""
        from gcs.web.server import WebServer  # aiohttp: imported only when serving

        control = None
        token = None
        if self.settings.control:
            control = WebControl(info)
            token = secrets.token_urlsafe(24)
        history = MissionHistory(
            mission_record(
                info.scenario,
                info.planner,
                info.seed,
                kind="live",
                keys=[info.sysid(u) for u in range(info.uav_count)],
                mission_id=info.mission_id,
                control=control is not None,
            ),
            partition=partition_record(info.scenario, info.planner),
        )
        observer = WebObserver(history, control)
        server = WebServer(
            history, self.settings.address, control=control, token=token, sock=self.sock
        )
        await server.start()
        _log.info(
            "web page on %s%s",
            server.url(),
            " (operator commands on: the token is in the address)" if token else "",
        )
        try:
            yield LivePage(
                history=history, observer=observer, settings=self.settings, report=self.report
            )
        finally:
            await server.close()
