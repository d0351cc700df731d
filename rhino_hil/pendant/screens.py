"""The pendant's tabs (jog, compliance, program, monitor, device) and its modal dialogs.

Panes never talk to the loop.  They post :class:`SendCommand` and :class:`JogRequest`
messages that bubble up to the app, which owns the command thread; the app in turn
calls each pane's ``show(view)`` after every poll.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from rich.text import Text
from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Grid, Horizontal, Vertical, VerticalScroll
from textual.message import Message
from textual.screen import ModalScreen
from textual.widgets import Button, Checkbox, DataTable, Input, Label, Select, Static

from rhino_hil.device import DeviceDescription
from rhino_hil.program import POSE_KEYS, Program, Waypoint

from .jog import AXES, JogMode, JogSpace, StepSize
from .view import SnapshotView, fmt_num
from .widgets import ForceReadout, JointReadout, LiveStatic, PoseReadout, TraceStrip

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
    "ProgramPane",
    "SendCommand",
    "WaypointEditScreen",
]

GAIN_FIELDS: tuple[tuple[str, str], ...] = (
    ("stiffness", "K [N/m]"),
    ("damping", "B [N s/m]"),
    ("mass", "M [kg]"),
    ("p_gain", "P"),
)
"""Per-axis gain fields of the ``gains`` command (DESIGN.md 4), with the units shown in the header."""

TASK_AXES: dict[str, tuple[str, ...]] = {"cylindrical": ("r", "z", "psi"), "cartesian": ("x", "y", "z")}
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


def _step_text(size: Any) -> str | None:
    """A host step size (``{"linear_m": 0.001, "angular_rad": 0.005}``) as ``1 mm / 0.29 deg``."""
    if not isinstance(size, dict):
        return None if size is None else str(size)
    parts = []
    if isinstance(size.get("linear_m"), int | float):
        parts.append(f"{size['linear_m'] * 1e3:g} mm")
    if isinstance(size.get("angular_rad"), int | float):
        parts.append(f"{math.degrees(size['angular_rad']):.2g} deg")
    return " / ".join(parts) or None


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
        jog = view.jog_state
        cap = jog.get("manual_speed_cap_mm_s", jog.get("speed_cap_mm_s"))
        step_sizes = jog.get("steps", {})
        size = _step_text(step_sizes.get(step.value) if isinstance(step_sizes, dict) else None)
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
        self.robust_text = "robustness: not checked yet"
        """The verdict line as plain text."""

    def compose(self) -> ComposeResult:
        with Grid(id="gain-grid"):
            yield Label("axis", classes="gain-head")
            for _, head in GAIN_FIELDS:
                yield Label(head, classes="gain-head")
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


# --- program ---------------------------------------------------------------------------


class ProgramPane(Vertical):
    """The waypoint table with teach, edit, reorder, go-to, step-through, run, save and load."""

    def __init__(self, id: str | None = None) -> None:
        super().__init__(id=id)
        self.program: Program | None = None

    def compose(self) -> ComposeResult:
        yield DataTable(id="wp-table", cursor_type="row", zebra_stripes=True)
        with Horizontal(classes="button-row"):
            yield Input(placeholder="waypoint name", id="wp-name", classes="short-input")
            yield Button("Teach (F7)", id="wp-teach", variant="primary")
            yield Button("Edit", id="wp-edit")
            yield Button("Delete", id="wp-delete")
            yield Button("Up", id="wp-up")
            yield Button("Down", id="wp-down")
            yield Button("Go to", id="wp-goto")
        with Horizontal(classes="button-row"):
            yield Button("Run", id="pb-run", variant="success")
            yield Button("Pause", id="pb-pause")
            yield Button("Resume", id="pb-resume")
            yield Button("Step", id="pb-step")
            yield Button("Stop program", id="pb-abort", variant="warning")
        with Horizontal(classes="button-row"):
            yield Input(placeholder="program.toml", id="prog-path")
            yield Button("Save", id="prog-save")
            yield Button("Load", id="prog-load")
        yield LiveStatic(id="pb-status", fixed_size=True)

    def on_mount(self) -> None:
        table = self.query_one("#wp-table", DataTable)
        table.add_columns("#", "name", "a", "b", "c", "speed mm/s", "impedance", "preset")

    def selected_index(self) -> int | None:
        """Row index under the table cursor, or None for an empty table."""
        table = self.query_one("#wp-table", DataTable)
        if self.program is None or not self.program.waypoints:
            return None
        return min(max(table.cursor_row, 0), len(self.program.waypoints) - 1)

    def set_program(self, program: Program | None, keep_row: int | None = None) -> None:
        """Show ``program`` in the table, keeping the cursor on ``keep_row`` if given."""
        self.program = program
        table = self.query_one("#wp-table", DataTable)
        row = table.cursor_row if keep_row is None else keep_row
        table.clear()
        if program is None:
            return
        keys = POSE_KEYS.get(program.frame, POSE_KEYS["cylindrical"])
        table.columns[table.ordered_columns[2].key].label = Text(keys[0])
        table.columns[table.ordered_columns[3].key].label = Text(keys[1])
        table.columns[table.ordered_columns[4].key].label = Text(keys[2])
        for i, wp in enumerate(program.waypoints):
            coords = [f"{v:.4f}" for v in wp.pose]
            table.add_row(
                str(i), wp.name, *coords, f"{wp.speed_mm_s:g}", "on" if wp.impedance else "off", wp.preset or ""
            )
        if program.waypoints:
            table.move_cursor(row=min(max(row, 0), len(program.waypoints) - 1))

    def show(self, view: SnapshotView) -> None:
        """Render the playback line."""
        pb = view.playback
        state = str(pb.get("state", "idle"))
        index = pb.get("index")
        n = len(self.program.waypoints) if self.program else 0
        name = self.program.name if self.program else "—"
        where = f" at waypoint {index}" if index is not None else ""
        self.query_one("#pb-status", LiveStatic).set(
            f"program {name!r}: {n} waypoints · playback {state}{where}", (name, n, state, where)
        )

    def teach_name(self) -> str:
        """The name typed for the next waypoint, or a fresh ``wpN``."""
        name = self.query_one("#wp-name", Input).value.strip()
        if name:
            return name
        taken = {wp.name for wp in self.program.waypoints} if self.program else set()
        i = len(taken) + 1
        while f"wp{i}" in taken:
            i += 1
        return f"wp{i}"

    def path(self) -> str:
        """The program file path typed in the path field."""
        return self.query_one("#prog-path", Input).value.strip()


class WaypointEditScreen(ModalScreen[Waypoint | None]):
    """Edit one waypoint's name, coordinates, speed and impedance."""

    BINDINGS = [Binding("escape", "cancel", "Cancel")]

    def __init__(self, waypoint: Waypoint, frame: str) -> None:
        super().__init__()
        self.waypoint = waypoint
        self.frame = frame

    def compose(self) -> ComposeResult:
        wp = self.waypoint
        keys = POSE_KEYS.get(self.frame, POSE_KEYS["cylindrical"])
        with Vertical(id="wp-dialog", classes="dialog"):
            yield Label(f"Edit waypoint {wp.name!r} ({self.frame})", classes="dialog-title")
            yield Input(wp.name, id="ed-name")
            for key, value in zip(keys, wp.pose, strict=True):
                yield Label(key)
                yield Input(f"{value:.5f}", id=f"ed-{key}", type="number")
            yield Label("speed_mm_s")
            yield Input(f"{wp.speed_mm_s:g}", id="ed-speed", type="number")
            yield Checkbox("impedance on this segment", wp.impedance, id="ed-impedance")
            yield Static("", id="ed-error", classes="error")
            with Horizontal(classes="button-row"):
                yield Button("OK", id="ed-ok", variant="primary")
                yield Button("Cancel", id="ed-cancel")

    @on(Button.Pressed, "#ed-ok")
    def _ok(self) -> None:
        keys = POSE_KEYS.get(self.frame, POSE_KEYS["cylindrical"])
        values = [_parse_float(self.query_one(f"#ed-{k}", Input).value) for k in keys]
        speed = _parse_float(self.query_one("#ed-speed", Input).value)
        name = self.query_one("#ed-name", Input).value.strip()
        if any(v is None for v in values) or speed is None or speed <= 0 or not name:
            self.query_one("#ed-error", Static).update("every field needs a number (speed > 0) and a name")
            return
        from dataclasses import replace

        pose = (float(values[0] or 0.0), float(values[1] or 0.0), float(values[2] or 0.0))
        self.dismiss(
            replace(
                self.waypoint,
                name=name,
                pose=pose,
                speed_mm_s=speed,
                impedance=self.query_one("#ed-impedance", Checkbox).value,
            )
        )

    @on(Button.Pressed, "#ed-cancel")
    def action_cancel(self) -> None:
        """Close without changes."""
        self.dismiss(None)


class ConfirmResetScreen(ModalScreen[bool]):
    """The deliberate second action that clears a latched stop: press Y or click Clear."""

    BINDINGS = [Binding("y", "confirm", "Clear stop"), Binding("escape,n", "cancel", "Keep stopped")]

    def __init__(self, reason: str) -> None:
        super().__init__()
        self.reason = reason

    def compose(self) -> ComposeResult:
        with Vertical(id="reset-dialog", classes="dialog"):
            yield Label("The robot is STOPPED (latched).", classes="dialog-title")
            yield Static(self.reason or "stop latched", id="reset-reason")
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
        self._parts: tuple[JointReadout, ForceReadout, PoseReadout, TraceStrip] | None = None

    def compose(self) -> ComposeResult:
        with Horizontal(id="monitor-top"):
            yield JointReadout(id="joints")
            yield ForceReadout(id="forces")
        yield PoseReadout(id="pose")
        yield TraceStrip(id="traces")
        with Horizontal(classes="button-row"):
            yield Button("Tare (F9)", id="tare")

    def show(self, view: SnapshotView, device: DeviceDescription | None, traces: bool = True) -> None:
        """Render every readout (the sparklines only when ``traces``)."""
        if self._parts is None:
            self._parts = (
                self.query_one(JointReadout), self.query_one(ForceReadout),
                self.query_one(PoseReadout), self.query_one(TraceStrip),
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
        yield Static(id="device-info")
        with Horizontal(classes="button-row", id="scene-row"):
            yield Label("scene ", classes="inline-label")
            yield Select([(s, s) for s in SCENES], value="table", allow_blank=False, id="scene-select")
            yield Button("Restart with scene", id="scene-restart", variant="warning")
        yield Static("", id="scene-note", classes="hint")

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


def fmt_pose(pose: Sequence[float], frame: str) -> str:
    """A waypoint pose for the event log."""
    keys = POSE_KEYS.get(frame, POSE_KEYS["cylindrical"])
    return " ".join(f"{k}={fmt_num(v, 4)}" for k, v in zip(keys, pose, strict=False))
