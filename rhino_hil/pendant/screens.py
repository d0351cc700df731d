"""The pendant's tabs (jog, compliance, program, monitor, device) and its modal dialogs.

Panes never talk to the loop.  They post :class:`SendCommand` and :class:`JogRequest`
messages that bubble up to the app, which owns the command thread; the app in turn
calls each pane's ``show(view)`` after every poll.
"""

from __future__ import annotations

import contextlib
import math
from typing import Any

from rich.text import Text
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Grid, Horizontal, Vertical, VerticalScroll
from textual.css.query import NoMatches
from textual.message import Message
from textual.screen import ModalScreen
from textual.widgets import Button, Checkbox, Input, Label, Select, Static

from rhino_hil.device import DeviceDescription
from rhino_hil.pendant.device_picker import DevicePicker
from rhino_hil.pendant.jog import AXES, JogMode, JogSpace, StepSize
from rhino_hil.pendant.plots import LivePlots
from rhino_hil.pendant.robust import RobustnessLine, check_robustness
from rhino_hil.pendant.view import SnapshotView
from rhino_hil.pendant.widgets import ForceReadout, JointReadout, LiveStatic, PoseReadout
from rhino_hil.teach.snapshot import JogStep
from rhino_hil.vocabulary import AXIS_NAMES

__all__ = [
    "GAIN_FIELDS",
    "SCENES",
    "TASK_AXES",
    "CompliancePane",
    "ConfirmResetScreen",
    "DevicePane",
    "JogPane",
    "JogRequest",
    "MonitorPane",
    "SendCommand",
]

GAIN_FIELDS: tuple[tuple[str, str], ...] = (
    ("stiffness", "K [N/m]"),
    ("damping", "B [N s/m]"),
    ("mass", "M [kg]"),
    ("p_gain", "P"),
)
"""Per-axis gain fields of the ``gains`` command (DESIGN.md 4), with the units shown in the header."""

TASK_AXES: dict[str, tuple[str, str, str]] = AXIS_NAMES
"""Task axes per frame, in task-vector order."""

SCENES: tuple[str, ...] = ("table", "pad", "frame", "free", "wall", "crank")
"""Scenes of the virtual Rhino (DESIGN.md 2) offered by the device tab."""


class SendCommand(Message):
    """A pane asks the app to send ``name(**args)`` to the loop."""

    def __init__(self, command: str, args: dict[str, Any] | None = None, note: str = "") -> None:
        super().__init__()
        self.command = command
        self.args = args or {}
        self.note = note


class JogRequest(Message):
    """A jog button was pressed: axis ``index`` of the active space, ``direction`` +1 or -1."""

    def __init__(self, index: int, direction: int) -> None:
        super().__init__()
        self.index = index
        self.direction = direction


def _parse_float(text: str) -> float | None:
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


# --- jog -----------------------------------------------------------------------------


def _step_text(size: JogStep | None) -> str | None:
    """A host step size (``linear_m 0.001, angular_rad 0.005``) as ``1 mm / 0.29 deg``."""
    if size is None:
        return None
    return f"{size.linear_m * 1e3:g} mm / {math.degrees(size.angular_rad):.2g} deg"


class JogPane(Vertical):
    """Jog settings and one minus/plus button pair per axis of the active space."""

    def __init__(self, id: str | None = None) -> None:
        super().__init__(id=id)
        self._space: JogSpace | None = None

    def compose(self) -> ComposeResult:
        yield LiveStatic(id="jog-settings", fixed_size=True)
        with Grid(id="jog-grid"):
            for i in range(6):
                yield Button("−", id=f"jog-{i}-minus", classes="jog-btn")
                yield Label("", id=f"jog-{i}-label", classes="jog-axis")
                yield Button("+", id=f"jog-{i}-plus", classes="jog-btn")
        with Horizontal(classes="button-row"):
            yield Button("Space (j)", id="jog-space")
            yield Button("Mode (m)", id="jog-mode")
            yield Button("Step (n)", id="jog-step")
            yield Button("Speed − (-)", id="jog-slower")
            yield Button("Speed + (+)", id="jog-faster")
        yield Static(
            "keys q/a w/s e/d r/f t/g y/h jog axis 1-6 (+/−) · cylindrical: radius, height, rotation "
            "(the thesis knobs) · space STOP",
            classes="hint",
        )

    def show(
        self, space: JogSpace, mode: JogMode, step: StepSize, override_pct: float, view: SnapshotView, active: str
    ) -> None:
        """Render the jog settings and relabel the axis buttons for ``space``."""
        jog = view.jog
        cap = jog.manual_speed_cap_mm_s if jog is not None else None
        size = _step_text(jog.step_size(step.value) if jog is not None else None)
        text = Text()
        text.append("space ", style="dim")
        text.append(f"{space.value:<12}", style="bold")
        text.append("mode ", style="dim")
        text.append(f"{mode.value:<11}", style="bold")
        text.append("step ", style="dim")
        text.append(f"{step.value}{'' if size is None else f' ({size})'}   ", style="bold")
        text.append("override ", style="dim")
        text.append(f"{override_pct:.0f} %   ", style="bold")
        text.append("manual cap ", style="dim")
        text.append(f"{cap} mm/s" if cap is not None else "host default", style="bold")
        text.append("\njogging ", style="dim")
        text.append(active or "—", style="bold green" if active else "dim")
        self.query_one("#jog-settings", LiveStatic).set(text, text.plain)
        if space is self._space:
            return
        self._space = space
        axes = AXES[space]
        for i in range(6):
            visible = i < len(axes)
            for part in ("minus", "label", "plus"):
                self.query_one(f"#jog-{i}-{part}").display = visible
            if visible:
                self.query_one(f"#jog-{i}-label", Label).update(f"{axes[i]:>8}")

    @on(Button.Pressed, ".jog-btn")
    def _jog_button(self, event: Button.Pressed) -> None:
        _, index, sign = (event.button.id or "jog-0-plus").split("-")
        self.post_message(JogRequest(int(index), +1 if sign == "plus" else -1))


# --- compliance -----------------------------------------------------------------------


class CompliancePane(VerticalScroll):
    """Per-axis K, B, M and P, the compliant axes, presets, and the robustness verdict."""

    def __init__(self, id: str | None = None) -> None:
        super().__init__(id=id)
        self._synced: dict[str, dict[str, float]] = {}
        self._frame = "cylindrical"
        self._key: object = None
        self._robust_key: object = None
        self.robust_text = "robustness: not checked yet"
        """The verdict line as plain text."""

    def compose(self) -> ComposeResult:
        with Grid(id="gain-grid"):
            yield Label("axis", classes="gain-head")
            for _, head in GAIN_FIELDS:
                yield Label(head, classes="gain-head", markup=False)
            yield Label("compliant", classes="gain-head")
            for i in range(3):
                yield Label("", id=f"gain-axis-{i}", classes="gain-axis")
                for fld, _ in GAIN_FIELDS:
                    yield Input(id=f"gain-{i}-{fld}", classes="gain-input", type="number")
                yield Checkbox("", id=f"gain-{i}-compliant", classes="gain-check")
        with Horizontal(classes="button-row"):
            yield Button("Apply gains", id="gains-apply", variant="primary")
            yield Button("Stiff", id="preset-stiff")
            yield Button("Writing", id="preset-writing")
            yield Button("Free", id="preset-free")
        with Horizontal(classes="button-row"):
            yield Label("environment stiffness K_E [N/m] ", classes="inline-label")
            yield Input("10000", id="env-stiffness", type="number", classes="short-input")
            yield Button("Check", id="robust-check")
        yield Static("robustness: not checked yet", id="robust-line")
        yield Static("", id="gain-status", classes="hint")

    def axes(self) -> tuple[str, ...]:
        """Task axes of the frame shown."""
        return TASK_AXES.get(self._frame, TASK_AXES["cylindrical"])

    def show(self, view: SnapshotView) -> None:
        """Refresh the fields from the host's gains, leaving any field the user is editing alone."""
        gains = view.gains
        compliant = set(view.compliant_axes)
        focused = self.screen.focused
        key = (repr(gains), tuple(sorted(compliant)), view.frame, view.preset, focused)
        if key == self._key:
            return
        self._key = key
        self._frame = view.frame if view.frame in TASK_AXES else "cylindrical"
        for i, axis in enumerate(self.axes()):
            self.query_one(f"#gain-axis-{i}", Label).update(axis)
            current = gains.get(axis, {})
            for fld, _ in GAIN_FIELDS:
                box = self.query_one(f"#gain-{i}-{fld}", Input)
                value = current.get(fld)
                if value is None or box is focused:
                    continue
                if self._synced.get(axis, {}).get(fld) != value:
                    box.value = f"{value:g}"
                    self._synced.setdefault(axis, {})[fld] = value
            check = self.query_one(f"#gain-{i}-compliant", Checkbox)
            if check is not focused and check.value != (axis in compliant):
                with check.prevent(Checkbox.Changed):
                    check.value = axis in compliant
        preset = view.preset
        self.query_one("#gain-status", Static).update(
            f"preset: {preset or 'custom'} · compliant: {', '.join(sorted(compliant)) or 'none'} · frame {self._frame}"
        )

    def gains_from_fields(self) -> list[dict[str, Any]]:
        """One ``gains`` command argument set per axis whose fields parse (bad fields are skipped)."""
        out = []
        for i, axis in enumerate(self.axes()):
            args: dict[str, Any] = {"axis": axis}
            for fld, _ in GAIN_FIELDS:
                value = _parse_float(self.query_one(f"#gain-{i}-{fld}", Input).value)
                if value is not None:
                    args[fld] = value
            if len(args) > 1:
                out.append(args)
        return out

    def environment_stiffness_n_m(self) -> float | None:
        """The stated environment stiffness K_E in N/m, or None if the field does not parse."""
        value = _parse_float(self.query_one("#env-stiffness", Input).value)
        return value if value is not None and value >= 0 else None

    def show_robustness(self, text: Text | str) -> None:
        """Show the robustness verdict line."""
        self.robust_text = text.plain if isinstance(text, Text) else text
        self.query_one("#robust-line", Static).update(text)

    def check_robustness(self, view: SnapshotView, force: bool = False) -> None:
        """Re-run the chapter-3 test in a worker thread when the settings, pose or K_E changed."""
        env = self.environment_stiffness_n_m()
        gains = view.gains
        if env is None or not gains:
            return
        joints = view.joint_rad(3)
        key = (repr(sorted(gains.items())), view.compliant_axes, view.frame, env,
               tuple(round(q, 2) for q in joints), view.impedance_on)
        if key == self._robust_key and not force:
            return
        self._robust_key = key
        self._run_robustness(gains, self.axes(), view.compliant_axes, joints, view.frame, env, view.impedance_on)

    @work(thread=True, exclusive=True, group="robustness")
    def _run_robustness(
        self, gains: dict[str, dict[str, float]], axes: tuple[str, ...], compliant: tuple[str, ...],
        joints: list[float], frame: str, env: float, impedance_on: bool,
    ) -> None:
        line = check_robustness(gains, axes, compliant, joints, frame, env, impedance_on=impedance_on)
        self.post_message(self.RobustnessDone(line))

    class RobustnessDone(Message):
        """Posted from the robustness worker with its verdict."""

        def __init__(self, line: RobustnessLine) -> None:
            super().__init__()
            self.line = line

    def on_compliance_pane_robustness_done(self, message: RobustnessDone) -> None:
        safe = message.line.proven_safe
        style = "bold green" if safe else "bold red" if safe is False else "yellow"
        with contextlib.suppress(NoMatches):  # a late result while the app tears its widgets down
            self.show_robustness(Text(f"robustness: {message.line.text}", style=style))

    @on(Button.Pressed, "#robust-check")
    def _robust_button(self) -> None:
        self._robust_key = None  # the next redraw (at most one poll away) runs the test again

    @on(Button.Pressed, "#gains-apply")
    def _apply(self) -> None:
        for args in self.gains_from_fields():
            self.post_message(SendCommand("gains", args, note=f"gains {args['axis']}"))

    @on(Button.Pressed, "#preset-stiff, #preset-writing, #preset-free")
    def _preset(self, event: Button.Pressed) -> None:
        name = (event.button.id or "preset-stiff").removeprefix("preset-")
        self._synced.clear()
        self.post_message(SendCommand("preset", {"name": name}, note=f"preset {name}"))

    @on(Checkbox.Changed, ".gain-check")
    def _compliant(self) -> None:
        axes = [a for i, a in enumerate(self.axes()) if self.query_one(f"#gain-{i}-compliant", Checkbox).value]
        self.post_message(SendCommand("compliant_axes", {"axes": axes}, note=f"compliant {axes}"))


class ConfirmResetScreen(ModalScreen[bool]):
    """The deliberate second action that clears a latched stop: press Y or click Clear."""

    BINDINGS = [Binding("y", "confirm", "Clear stop"), Binding("escape,n", "cancel", "Keep stopped")]

    def __init__(self, reason: str) -> None:
        super().__init__()
        self.reason = reason

    def compose(self) -> ComposeResult:
        with Vertical(id="reset-dialog", classes="dialog"):
            yield Label("The robot is STOPPED (latched).", classes="dialog-title")
            yield Static(self.reason or "stop latched", id="reset-reason", markup=False)
            yield Static("Clear the stop? The robot stays disabled until you enable it (F2).")
            with Horizontal(classes="button-row"):
                yield Button("Clear stop (y)", id="reset-yes", variant="error")
                yield Button("Keep stopped (n)", id="reset-no")

    @on(Button.Pressed, "#reset-yes")
    def action_confirm(self) -> None:
        """Confirm the reset."""
        self.dismiss(True)

    @on(Button.Pressed, "#reset-no")
    def action_cancel(self) -> None:
        """Keep the stop latched."""
        self.dismiss(False)


# --- monitor and device -------------------------------------------------------------------


class MonitorPane(VerticalScroll):
    """Live readouts: joints, pose, forces, limits, traces, and the tare button."""

    def __init__(self, id: str | None = None) -> None:
        super().__init__(id=id)
        self._parts: tuple[JointReadout, ForceReadout, PoseReadout, LivePlots] | None = None

    def compose(self) -> ComposeResult:
        with Horizontal(id="monitor-top"):
            yield JointReadout(id="joints")
            yield ForceReadout(id="forces")
        yield PoseReadout(id="pose")
        yield LivePlots(id="plots")  # axes and units, in place of the sparklines (issue 15)
        with Horizontal(classes="button-row"):
            yield Button("Tare (F9)", id="tare")

    def show(self, view: SnapshotView, device: DeviceDescription | None, traces: bool = True) -> None:
        """Render every readout (the sparklines only when ``traces``)."""
        if self._parts is None:
            self._parts = (
                self.query_one(JointReadout), self.query_one(ForceReadout),
                self.query_one(PoseReadout), self.query_one(LivePlots),
            )
        joints, forces, pose, strip = self._parts
        joints.show(view, device)
        forces.show(view, device)
        pose.show(view)
        if traces:
            strip.redraw()

    @on(Button.Pressed, "#tare")
    def _tare(self) -> None:
        self.post_message(SendCommand("tare", {}, note="tare"))


class DevicePane(Vertical):
    """What is connected, and for a virtual Rhino the scene it runs."""

    class SceneChosen(Message):
        """The user asked to restart the virtual device with ``scene``."""

        def __init__(self, scene: str) -> None:
            super().__init__()
            self.scene = scene

    def compose(self) -> ComposeResult:
        yield Static(id="device-info", markup=False)
        with Horizontal(classes="button-row", id="scene-row"):
            yield Label("scene ", classes="inline-label")
            yield Select([(s, s) for s in SCENES], value="table", allow_blank=False, id="scene-select")
            yield Button("Restart with scene", id="scene-restart", variant="warning")
        yield Static("", id="scene-note", classes="hint")
        yield DevicePicker(classes="button-row", id="device-picker")  # issue 15: connect without restarting

    def show_device(self, device: DeviceDescription | None, url: str, virtual: bool, scene: str | None) -> None:
        """Render the device description and enable the scene picker for virtual devices."""
        if device is None:
            self.query_one("#device-info", Static).update(f"connecting to {url} ...")
            return
        lines = [
            f"url        {url}",
            f"kind       {device.kind.name.lower()}{' (lockstep)' if device.lockstep else ''}",
            f"serial     {device.serial}   firmware {'.'.join(map(str, device.firmware))}",
            f"protocol   {device.proto_version[0]}.{device.proto_version[1]}",
            f"joints     {', '.join(device.joint_names)}",
            f"cells      {', '.join(device.cell_names)}",
            f"rates      {', '.join(map(str, device.rates_hz))} Hz   voltage limit {device.voltage_limit_mv} mV",
        ]
        self.query_one("#device-info", Static).update("\n".join(lines))
        self.query_one("#scene-row").display = virtual
        note = (
            "restarting spawns a fresh virtual Rhino with the chosen scene (the loop reconnects)"
            if virtual and scene is not None
            else "scene choice needs a virtual Rhino started by the pendant (spawn: URL)"
            if virtual
            else "a real board: no scenes"
        )
        self.query_one("#scene-note", Static).update(note)
        if scene in SCENES:
            select = self.query_one("#scene-select", Select)
            if select.value != scene:
                with select.prevent(Select.Changed):
                    select.value = scene

    @on(Button.Pressed, "#scene-restart")
    def _restart(self) -> None:
        value = self.query_one("#scene-select", Select).value
        if isinstance(value, str):
            self.post_message(self.SceneChosen(value))
