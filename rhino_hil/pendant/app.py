"""The teach pendant: a Textual app that drives the impedance app through the loop client.

The loop runs in its own process (:class:`rhino_hil.loop.client.LoopClient`); this app
only reads snapshots from a timer (:data:`POLL_HZ`) and sends commands through a
:class:`~rhino_hil.pendant.bridge.CommandRunner` thread, so nothing the UI does can
block a control cycle and nothing the loop does can freeze the UI.  Opening the
client (handshake, process start) and restarting a virtual device with another
scene happen in thread workers that report back with ``post_message``.
"""

from __future__ import annotations

import asyncio
import os
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from textual import on
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.css.query import NoMatches
from textual.dom import NoScreen
from textual.widgets import Button, Footer, TabbedContent, TabPane

from protocol import DeviceKind
from rhino_hil.device import DeviceDescription
from rhino_hil.loop.contract import EventKind, Snapshot
from rhino_hil.pendant.arm_view import ArmView
from rhino_hil.pendant.bridge import (
    ClientFactory,
    ClientReady,
    CommandDone,
    CommandResult,
    CommandRunner,
    Launcher,
    PendantClient,
    is_spawn_url,
    set_thread_nice,
    spawn_params,
    with_params,
)
from rhino_hil.pendant.device_picker import DevicePicker
from rhino_hil.pendant.jog import (
    AXES,
    JOG_KEYS,
    JogDecision,
    JogKeyTracker,
    JogMode,
    JogSpace,
    StepSize,
    axis_for_key,
    next_override_percent,
)
from rhino_hil.pendant.plots import LivePlots
from rhino_hil.pendant.program_pane import Note, ProgramPane
from rhino_hil.pendant.screens import (
    CompliancePane,
    ConfirmResetScreen,
    DevicePane,
    JogPane,
    JogRequest,
    MonitorPane,
    SendCommand,
)
from rhino_hil.pendant.view import LinkMonitor, LinkStatus, SnapshotView
from rhino_hil.pendant.widgets import EventLog, SidePose, StatusBar

__all__ = ["EVENTS_EVERY_POLLS", "EXIT_GRACE_S", "EXIT_SIGNALS", "POLL_HZ", "TABS", "UI_NICE", "PendantApp"]

EXIT_GRACE_S = 5.0
"""After a signal, how long Textual's exit may take before the process ends without it (assumed:
restoring a live terminal takes well under 0.1 s; only a terminal that went away makes it hang)."""

EXIT_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGTERM, signal.SIGHUP)
"""Signals that quit the pendant the way ctrl+q does: jog cancelled, the loop closed (it DISABLEs the
device, which a spawned device's transport then stops, removing its temporary directory), then,
on SIGTERM, Textual's exit restores the terminal (exit code 143, as a shell reports the signal).
SIGHUP is what a closed terminal or ``tmux kill-session`` sends: there is no terminal left to
restore, so after the orderly part the process ends by SIGHUP's default action.  Without these
handlers either signal ended the process at once (SIGTERM left the terminal in the alternate screen
with mouse reporting on)."""

UI_NICE = 10
"""Nice value of the pendant's UI thread under ``rhino-hil tui``: rendering is the least urgent work
on the machine, so it yields to the loop and the virtual device (CFS weight 110 against 1024 at
nice 0).  Measured here it did not change the loop's late fraction much: what costs the device its
deadlines on two shared cores is any wake-up burst of a busy neighbour (``rhino-hil bench pendant``)."""

POLL_HZ = 25.0
"""Snapshot poll and redraw rate (the brief asks 20-30 Hz; a terminal shows little more)."""

EVENTS_EVERY_POLLS = 5
"""Drain the loop's events every this many polls (5 Hz)."""

TRACE_EVERY_POLLS = 6
"""Redraw the sparklines every this many polls (about 4 Hz; they sample at every poll).  Sparklines are the
most expensive thing the pendant draws (a blended colour per cell); 4 Hz halves the pendant's CPU on
the monitor tab against 12.5 Hz, and a trace of the last few seconds needs no more."""

REDRAW_EVERY_POLLS = 3
"""Draw readouts and tabs every this many polls (8.3 Hz: as fast as anyone reads digits).  Each
drawn frame costs the pendant several ms of CPU that the device process, which shares the two
cores with it, needs for its own deadlines."""

TABS: tuple[str, ...] = ("jog", "compliance", "program", "monitor", "device")
"""Tab ids (``tab-<name>``), in the order of the number keys 1-5."""

_JOG_ACTIONS = frozenset({"jog_key", "jog_space", "jog_mode", "jog_step", "speed"})


class PendantApp(App[int]):
    """The teach pendant.

    Parameters
    ----------
    url
        Device URL (a port path, ``spawn:?scene=...`` ...).
    client_factory
        Opens a client on a URL; ``rhino_hil.loop.client.LoopClient`` by default.
    client
        An already open client (then ``client_factory`` is only used to restart).
    clock
        Monotonic clock in seconds (tests pass a fixed one for screenshots).
    poll_hz
        Snapshot poll rate; 0 disables the timer (tests that drive :meth:`poll` themselves).
    jog_tracker
        Autorepeat tracker for continuous jogging (tests pass their own timeouts).
    ui_nice
        Nice value for the UI thread while the app runs (``rhino-hil tui`` uses
        :data:`UI_NICE`; 0 leaves the priority alone).
    """

    CSS_PATH = str(Path(__file__).with_name("pendant.tcss"))
    TITLE = "rhino-hil teach pendant"
    BINDINGS = [
        Binding("space", "stop", "STOP", priority=True),
        Binding("f2", "enable", "Enable"),
        Binding("f3", "disable", "Disable"),
        Binding("f4", "reset", "Reset stop"),
        Binding("f5", "impedance", "Impedance"),
        Binding("f6", "frame", "Frame"),
        Binding("f7", "teach", "Teach"),
        Binding("f9", "tare", "Tare"),
        Binding("ctrl+q", "quit", "Quit", priority=True),
        Binding("j", "jog_space", "Space", show=False),
        Binding("m", "jog_mode", "Mode", show=False),
        Binding("n", "jog_step", "Step", show=False),
        Binding("plus,equals_sign", "speed(1)", "Speed+", show=False),
        Binding("minus", "speed(-1)", "Speed-", show=False),
        *[Binding(str(i + 1), f"tab('{name}')", name.title(), show=False) for i, name in enumerate(TABS)],
        *[Binding(k, f"jog_key('{k}')", "jog", show=False) for pair in JOG_KEYS for k in pair],
    ]

    def __init__(
        self,
        url: str,
        client_factory: ClientFactory | None = None,
        *,
        client: PendantClient | None = None,
        clock: Callable[[], float] = time.monotonic,
        poll_hz: float = POLL_HZ,
        jog_tracker: JogKeyTracker | None = None,
        ui_nice: int = 0,
    ) -> None:
        super().__init__()
        # multiprocessing starts its resource tracker with sys.stderr's descriptor; once Textual runs,
        # sys.stderr is a capture object without one, and spawning the loop process from a worker
        # fails ("bad value(s) in fds_to_keep").  Start the tracker now, while stderr is real.
        from multiprocessing import resource_tracker

        resource_tracker.ensure_running()
        self._launcher = Launcher()  # started before the UI thread lowers its priority: spawns keep nice 0
        self.ui_nice = ui_nice
        self._nice_before: int | None = None
        self.url = url
        self._factory = client_factory or _default_factory
        self.client: PendantClient | None = client
        self._owns_client = client is None
        self.runner: CommandRunner | None = None
        self.device: DeviceDescription | None = None
        self.clock = clock
        self.poll_hz = poll_hz
        self.tracker = jog_tracker or JogKeyTracker()
        self.monitor = LinkMonitor()
        self.view = SnapshotView(None)
        self.link = LinkStatus("connecting", float("inf"), 0.0)
        self.jog_space = JogSpace.CYLINDRICAL
        self.jog_mode = JogMode.CONTINUOUS
        self.step_size = StepSize.SMALL
        self.override_pct = 25
        self._override_synced = False
        self.reconnecting = False
        """True while a scene change restarts the device (shown on the status bar)."""
        self.polls = 0
        self.results: list[CommandResult] = []

    # --- layout --------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        yield StatusBar(id="status")
        with Horizontal(id="main"):
            with TabbedContent(initial="tab-jog", id="tabs"):
                with TabPane("1 Jog", id="tab-jog"), Horizontal(classes="with-arm"):
                    yield JogPane(id="jog")
                    yield ArmView(id="arm-jog")
                with TabPane("2 Compliance", id="tab-compliance"):
                    yield CompliancePane(id="compliance")
                with TabPane("3 Program", id="tab-program"), Horizontal(classes="with-arm"):
                    yield ProgramPane(id="program")
                    yield ArmView(id="arm-program")
                with TabPane("4 Monitor", id="tab-monitor"):
                    yield MonitorPane(id="monitor")
                with TabPane("5 Device", id="tab-device"):
                    yield DevicePane(id="device")
            with Vertical(id="side"):
                yield Button("STOP (space)", id="stop", variant="error")
                yield Button("Enable F2", id="enable", variant="success")
                yield Button("Disable F3", id="disable")
                yield Button("Reset F4", id="reset", variant="warning")
                yield Button("Impedance F5", id="impedance", variant="primary")
                yield Button("Frame F6", id="frame")
                yield SidePose(id="side-pose")
        yield EventLog(id="log", max_lines=500, wrap=False)
        yield Footer()

    def on_mount(self) -> None:
        if self.ui_nice:
            self._nice_before = set_thread_nice(self.ui_nice)
        self._install_signal_handlers()
        self._status = self.query_one(StatusBar)
        self._side_pose = self.query_one(SidePose)
        self._tabs = self.query_one(TabbedContent)
        self._traces = self.query_one(LivePlots)
        self._event_log = self.query_one(EventLog)
        self._program = self.query_one(ProgramPane)
        self._compliance = self.query_one(CompliancePane)
        self._device_pane = self.query_one(DevicePane)
        self._panes = (self.query_one(JogPane), self._compliance, self._program, self.query_one(MonitorPane))
        if self.client is not None:
            self._use_client(self.client)
        else:
            self._connect(self.url, None)
        if self.poll_hz > 0:
            self.set_interval(1.0 / self.poll_hz, self.poll, name="poll")
        self.poll()

    # --- connection ----------------------------------------------------------------------
    def _use_client(self, client: PendantClient) -> None:
        self.client = client
        self.runner = CommandRunner(client, self._post_result)
        self.monitor.reset()
        self._override_synced = False
        self.reconnecting = False
        try:
            self.device = client.device
        except Exception as exc:  # the client failed between handshake and now
            self.device = None
            self.log_note(f"device description unavailable: {exc}", "warning")
        self._device_pane.show_device(self.device, self.url, self.is_virtual, self.scene)
        if self.device is not None:
            self._status.joint_names = self.device.joint_names
        self.log_note(f"connected to {self.url}")
        self.send("program_get", tag="program")

    def _post_result(self, result: CommandResult) -> None:
        """Called on the command thread: hand the result to the UI without waiting for it."""
        self.post_message(CommandDone(result))

    def _connect(self, url: str, old: PendantClient | None) -> None:
        """Close ``old`` (if any) and open a client on ``url`` on the launcher thread (off the UI thread)."""

        def job() -> None:
            if old is not None:
                old.close()
            try:
                client = self._factory(url)
            except Exception as exc:  # shown in the log and status bar; the user may quit or retry
                self.post_message(ClientReady(None, url, f"{type(exc).__name__}: {exc}"))
                return
            self.post_message(ClientReady(client, url))

        self._launcher.submit(job)

    def on_client_ready(self, message: ClientReady) -> None:
        self.url = message.url
        if message.client is None:
            self.reconnecting = False
            self.log_note(f"cannot open {message.url}: {message.error}", "fault")
            self.notify(message.error, title="connection failed", severity="error", markup=False)
            return
        self._use_client(message.client)

    @property
    def is_virtual(self) -> bool:
        """Whether the device is a virtual Rhino (scene picker available)."""
        return self.device is not None and self.device.kind == DeviceKind.VIRTUAL

    @property
    def scene(self) -> str | None:
        """The scene of a spawned virtual device, from its URL (None when not spawned here)."""
        return spawn_params(self.url).get("scene", "table") if is_spawn_url(self.url) else None

    def restart_scene(self, scene: str) -> bool:
        """Restart the spawned virtual Rhino with ``scene``; False if the device was not spawned here."""
        if not is_spawn_url(self.url):
            self.log_note("scene change needs a device spawned by the pendant (spawn: URL)", "warning")
            return False
        self.log_note(f"restarting the virtual Rhino with scene {scene!r}")
        self.switch_device(with_params(self.url, scene=scene), note=False)
        return True

    def switch_device(self, url: str, *, note: bool = True) -> None:
        """Close the loop client and connect to ``url`` (the device picker, a scene change), without restarting."""
        if note:
            self.log_note(f"connecting to {url}")
        old, self.client = self.client, None
        if not self._owns_client:
            old = None  # the caller's client: theirs to close
        self._owns_client = True
        if self.runner is not None:
            self.runner.close()
            self.runner = None
        self.tracker.cancel()
        self.reconnecting = True
        self.device = None
        self._connect(url, old)

    def on_device_picker_connect_to(self, message: DevicePicker.ConnectTo) -> None:
        self.switch_device(message.url)

    def _install_signal_handlers(self) -> None:
        """Quit in order on :data:`EXIT_SIGNALS` (only where asyncio may handle signals: the main thread)."""
        self._signal_loop: asyncio.AbstractEventLoop | None = None
        self._quitting = False
        if threading.current_thread() is not threading.main_thread():
            return
        loop = asyncio.get_running_loop()
        for sig in EXIT_SIGNALS:
            loop.add_signal_handler(sig, self._quit_on_signal, sig)
        self._signal_loop = loop

    def _quit_on_signal(self, sig: signal.Signals) -> None:
        """A signal handler on the event loop: what ctrl+q does, then exit with 128 + the signal number."""
        if self._quitting:  # a second signal (a hang-up brings SIGHUP and SIGCONT, tmux may add more): one exit
            return
        self._quitting = True
        self.tracker.cancel()
        self.shutdown()  # DISABLE sent, loop and device processes ended, the device's temporary directory gone
        code = 128 + int(sig)
        if sig == signal.SIGHUP:
            # The terminal hung up: nothing to restore, and Textual's teardown would write to it (its
            # output thread dies on EIO, and the teardown then waits for it forever).  End the
            # process the way the signal would have, now that the orderly part is done.
            signal.signal(sig, signal.SIG_DFL)
            os.kill(os.getpid(), sig)
        # Textual's exit restores the terminal; should it hang (a terminal gone meanwhile), end anyway.
        timer = threading.Timer(EXIT_GRACE_S, os._exit, (code,))
        timer.daemon = True
        timer.start()
        self.exit(code)

    def on_unmount(self) -> None:
        if getattr(self, "_signal_loop", None) is not None:
            for sig in EXIT_SIGNALS:
                self._signal_loop.remove_signal_handler(sig)  # type: ignore[union-attr]
            self._signal_loop = None
        if self._nice_before is not None:
            set_thread_nice(self._nice_before)  # back to what it was (needs privilege; else stays lowered)
            self._nice_before = None

    def shutdown(self) -> None:
        """Stop the command thread and close the client (which stops a spawned device); idempotent."""
        self._launcher.close()
        if self.runner is not None:
            self.runner.close()
            self.runner = None
        if self.client is not None:
            client, self.client = self.client, None
            if self._owns_client:
                client.close()

    # --- polling -------------------------------------------------------------------------
    def poll(self) -> None:
        """Read the latest snapshot and redraw; called by the timer at :data:`POLL_HZ`."""
        now = self.clock()
        self.polls += 1
        snap: Snapshot[Any] | None = None
        if self.client is not None:
            try:
                snap = self.client.snapshot()
            except Exception as exc:  # a dead loop process: show it, keep the UI alive
                self.log_note(f"snapshot failed: {exc}", "fault")
                self.monitor.mark_lost()
        if snap is not None:
            self.view = SnapshotView(snap)
        self.link = self.monitor.update_from(self.view if snap is not None else None, now)
        if not self._override_synced and self.view.app is not None:
            self.override_pct = int(self.view.app.speed_override_pct)
            self._override_synced = True
        decision = self.tracker.poll(now)
        if decision is JogDecision.STOP:
            self.send("jog_stop")
        elif decision is JogDecision.RENEW and self.tracker.active is not None:
            self.send("jog", self.tracker.active.command_args(self.jog_mode, self.step_size))
        self._traces.push(self.view)
        if self.polls % EVENTS_EVERY_POLLS == 0:
            self._drain_events()
        try:
            with self.batch_update():
                self.redraw(full=self.polls % REDRAW_EVERY_POLLS == 0)
        except (NoMatches, NoScreen):  # the app is tearing its widgets down while the timer still ticks
            return

    def _drain_events(self) -> None:
        if self.client is None:
            return
        try:
            events = self.client.events()
        except Exception as exc:  # as in poll
            self.log_note(f"events failed: {exc}", "fault")
            return
        log = self._event_log
        for event in events:
            log.add_event(event)
            if event.kind is EventKind.LINK_LOST:
                self.monitor.mark_lost()

    def redraw(self, full: bool = True) -> None:
        """Render the status bar and, when ``full``, the side pose and the visible tab.

        The status bar is checked on every poll (a stop or a trip shows at once); everything else
        is drawn on every :data:`REDRAW_EVERY_POLLS`-th poll, in one batch, so the screen is
        composed about 8 times a second (composition is most of the pendant's CPU).
        """
        label = self._device_label()
        self._status.show(self.link, self.view, label, self.reconnecting, self.clock())
        if not full:
            return
        self._side_pose.show(self.view)
        active = self.active_tab
        view = self.view
        jog_pane, compliance, program, monitor = self._panes
        if active == "jog":
            jog = self.tracker.active
            text = f"{jog.axis} {'+' if jog.direction > 0 else '−'}" if jog else ""
            jog_pane.show(self.jog_space, self.jog_mode, self.step_size, self.override_pct, view, text)
            self._show_arm("arm-jog")
        elif active == "compliance":
            compliance.show(view)
            compliance.check_robustness(view)
        elif active == "program":
            program.show(view)
            self._show_arm("arm-program")
        elif active == "monitor":
            monitor.show(view, self.device, traces=self.polls % TRACE_EVERY_POLLS == 0)

    def _show_arm(self, widget_id: str) -> None:
        if self.polls % (2 * REDRAW_EVERY_POLLS) != 0:
            return  # the arm view at about 4 Hz: a big Static costs Textual several ms to compose
        arm = self.query_one(f"#{widget_id}", ArmView)
        arm.set_scene(self.scene, self.is_virtual)
        arm.show(self.view, self._program.program)

    def _device_label(self) -> str:
        if self.device is None:
            return self.url
        kind = self.device.kind.name.lower()
        scene = f" scene {self.scene}" if self.scene else ""
        return f"{kind} {self.device.serial}{scene}"

    @property
    def active_tab(self) -> str:
        """Name of the tab shown (``jog``, ``compliance`` ...)."""
        return str(self._tabs.active).removeprefix("tab-")

    # --- commands ------------------------------------------------------------------------
    def send(self, command: str, args: dict[str, Any] | None = None, tag: str = "") -> bool:
        """Queue ``command`` with ``args`` for the loop; False (and a log line) when not connected."""
        if self.runner is None:
            self.log_note(f"{command}: not connected", "warning")
            return False
        self.runner.submit(command, args, tag)
        return True

    def on_command_done(self, message: CommandDone) -> None:
        result = message.result
        self.results.append(result)
        del self.results[:-200]
        if not result.ok:
            if result.name == "jog" and self.tracker.cancel():
                self.send("jog_stop")  # a refused jog is not renewed while the key stays down
            if result.error != "dropped by stop":
                self.log_note(f"{result.name} failed: {result.error}", "warning")
            if result.name == "program_set":
                self.send("program_get", tag="program")  # show the host's program, not the refused edit
            return
        if result.name in ("teach", "program_set"):
            self.send("program_get", tag="program")
        elif result.name == "program_get":
            problem = self._program.show_host_program(result.value)
            if problem:
                self.log_note(problem, "warning")
        elif result.name in ("enable", "disable", "clear", "stop", "preset", "tare", "impedance", "frame"):
            self.log_note(f"{result.name} done")

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        """Jog keys act only while the jog tab is shown."""
        if action in _JOG_ACTIONS:
            try:
                return self.active_tab == "jog"
            except Exception:  # before the tabs are mounted
                return False
        return True

    # --- actions: safety -----------------------------------------------------------------
    def action_stop(self) -> None:
        """Latching stop: drop queued commands, send STOP next."""
        self.tracker.cancel()
        if self.runner is not None:
            self.runner.stop_now()
        self.log_note("STOP", "fault")

    def action_enable(self) -> None:
        """Enable the device."""
        self.send("enable")

    def action_disable(self) -> None:
        """Disable the device (outputs zero, not latched)."""
        self.tracker.cancel()
        self.send("disable")

    def action_reset(self) -> None:
        """Ask for the deliberate confirmation that clears a latched stop or fault."""
        state = self.view.device_state
        if state not in ("stopped", "faulted") and not self.view.supervisor_trip:
            self.log_note(f"nothing to reset (device {state})")
            return
        reason = self.view.supervisor_trip or f"device {state}"

        def done(confirmed: bool | None) -> None:
            if confirmed:
                self.send("clear")
                self.log_note("stop cleared by the user")
            else:
                self.log_note("reset cancelled: still stopped")

        self.push_screen(ConfirmResetScreen(reason), done)

    def action_impedance(self) -> None:
        """Toggle impedance control."""
        self.send("impedance", {"on": not self.view.impedance_on})

    def action_frame(self) -> None:
        """Switch the task frame between cylindrical and Cartesian."""
        new = "cartesian" if self.view.frame == "cylindrical" else "cylindrical"
        self.send("frame", {"name": new})

    def action_tare(self) -> None:
        """Null the load cells."""
        self.send("tare")

    def action_tab(self, name: str) -> None:
        """Show tab ``name``."""
        self._tabs.active = f"tab-{name}"

    async def action_quit(self) -> None:
        """Stop any jog, close the loop (and a spawned device), and exit."""
        self.tracker.cancel()
        self.shutdown()
        self.exit(0)

    # --- actions: jog --------------------------------------------------------------------
    def action_jog_key(self, key: str) -> None:
        """A jog key press (first or autorepeat)."""
        target = axis_for_key(self.jog_space, key)
        if target is not None:
            self._jog(AXES[self.jog_space].index(target.axis), target.direction)

    def _jog(self, index: int, direction: int) -> None:
        axes = AXES[self.jog_space]
        if index >= len(axes):
            return
        target = axis_for_key(self.jog_space, JOG_KEYS[index][0 if direction > 0 else 1])
        if target is None:
            return
        args = target.command_args(self.jog_mode, self.step_size)
        if self.jog_mode is JogMode.STEP:
            self.send("jog", args)
            return
        decision = self.tracker.press(target, self.clock())
        if decision is JogDecision.SWITCH:
            self.send("jog_stop")
        if decision in (JogDecision.START, JogDecision.SWITCH, JogDecision.RENEW):
            self.send("jog", args)

    def on_jog_request(self, message: JogRequest) -> None:
        self._jog(message.index, message.direction)

    def action_jog_space(self) -> None:
        """Cycle joint -> cylindrical -> Cartesian."""
        if self.tracker.cancel():
            self.send("jog_stop")
        self.jog_space = self.jog_space.next()

    def action_jog_mode(self) -> None:
        """Toggle continuous / step jogging."""
        if self.tracker.cancel():
            self.send("jog_stop")
        self.jog_mode = JogMode.STEP if self.jog_mode is JogMode.CONTINUOUS else JogMode.CONTINUOUS

    def action_jog_step(self) -> None:
        """Cycle the step increment small -> medium -> large."""
        self.step_size = self.step_size.next()

    def action_speed(self, direction: int) -> None:
        """Raise or lower the speed override by one step."""
        self.override_pct = next_override_percent(self.override_pct, direction)
        self.send("speed_override", {"percent": self.override_pct})

    # --- buttons and pane messages ----------------------------------------------------------
    @on(Button.Pressed, "#side Button, #jog-space, #jog-mode, #jog-step, #jog-slower, #jog-faster")
    def _action_button(self, event: Button.Pressed) -> None:
        actions: dict[str, Callable[[], Any]] = {
            "stop": self.action_stop,
            "enable": self.action_enable,
            "disable": self.action_disable,
            "reset": self.action_reset,
            "impedance": self.action_impedance,
            "frame": self.action_frame,
            "jog-space": self.action_jog_space,
            "jog-mode": self.action_jog_mode,
            "jog-step": self.action_jog_step,
            "jog-slower": lambda: self.action_speed(-1),
            "jog-faster": lambda: self.action_speed(+1),
        }
        action = actions.get(event.button.id or "")
        if action is not None:
            action()

    def on_note(self, message: Note) -> None:
        self.log_note(message.text, message.level)

    def on_send_command(self, message: SendCommand) -> None:
        if self.send(message.command, message.args) and message.note:
            self.log_note(message.note)

    def on_device_pane_scene_chosen(self, message: DevicePane.SceneChosen) -> None:
        self.restart_scene(message.scene)

    # --- program ------------------------------------------------------------------------
    def action_teach(self) -> None:
        """Record the current pose as a waypoint."""
        name = self._program.teach_name()
        if self.send("teach", {"name": name}):
            self.log_note(f"teach {name!r}")

    # --- log ------------------------------------------------------------------------------------
    def log_note(self, text: str, level: str = "info") -> None:
        """Write a pendant line to the event log."""
        log: EventLog | None = getattr(self, "_event_log", None)  # None before mount
        if log is not None:
            log.add_note(text, level)


def _default_factory(url: str) -> PendantClient:
    from rhino_hil.loop import LoopClient

    client: PendantClient = LoopClient(url)
    return client
