"""The program tab: the waypoint table, teach, edit, reorder, go-to, playback, save and load.

The host owns the program (``teach``, ``program_set``, ``program_get`` of DESIGN.md 4); this
pane shows the copy the app last fetched and turns every edit into a whole new program sent
with ``program_set``, after which the app fetches it again.  Files are the TOML format of
``rhino-hil run`` (:mod:`rhino_hil.teach.program`), written atomically.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.message import Message
from textual.screen import ModalScreen
from textual.widgets import Button, Checkbox, DataTable, Input, Label, Static

from rhino_hil.errors import ProgramError
from rhino_hil.pendant.screens import SendCommand, _parse_float
from rhino_hil.pendant.view import SnapshotView
from rhino_hil.pendant.widgets import LiveStatic
from rhino_hil.teach.program import POSE_KEYS, Program, Waypoint, load_program, program_from_dict, save_program

__all__ = ["Note", "ProgramPane", "WaypointEditScreen"]


class Note(Message):
    """A line for the event log from a pane (``level`` info, warning or fault)."""

    def __init__(self, text: str, level: str = "info") -> None:
        super().__init__()
        self.text = text
        self.level = level


class ProgramPane(Vertical):
    """The waypoint table with teach, edit, reorder, go-to, step-through, run, save and load."""

    def __init__(self, id: str | None = None) -> None:
        super().__init__(id=id)
        self.program: Program | None = None
        self._frame = ""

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
        self._set_columns("cylindrical")

    def _set_columns(self, frame: str) -> None:
        table = self.query_one("#wp-table", DataTable)
        table.clear(columns=True)
        table.add_columns("#", "name", *POSE_KEYS.get(frame, POSE_KEYS["cylindrical"]), "speed mm/s", "impedance",
                          "preset")
        self._frame = frame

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
        if program.frame != self._frame:
            self._set_columns(program.frame)
        for i, wp in enumerate(program.waypoints):
            coords = [f"{v:.4f}" for v in wp.pose]
            table.add_row(
                str(i), wp.name, *coords, f"{wp.speed_mm_s:g}", "on" if wp.impedance else "off", wp.preset or ""
            )
        if program.waypoints:
            table.move_cursor(row=min(max(row, 0), len(program.waypoints) - 1))

    def show_host_program(self, value: Any) -> str:
        """Show the host's answer to ``program_get`` (plain data or None); return a problem, or ""."""
        try:
            program = None if value is None else value if isinstance(value, Program) else program_from_dict(
                value, source="<host>"
            )
        except ProgramError as exc:
            return f"host program unreadable: {exc}"
        self.set_program(program)
        return ""

    def show(self, view: SnapshotView) -> None:
        """Render the playback line."""
        pb = view.playback
        state = pb.state if pb is not None else "idle"
        index = pb.index if pb is not None else None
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

    def _send_program(self, program: Program, note: str) -> None:
        self.post_message(SendCommand("program_set", {"program": program.to_dict()}, note=note))

    @on(Button.Pressed, "#wp-teach")
    def _teach_button(self) -> None:
        name = self.teach_name()
        self.post_message(SendCommand("teach", {"name": name}, note=f"teach {name!r}"))

    @on(Button.Pressed, "#wp-delete, #wp-up, #wp-down")
    def _edit_rows(self, event: Button.Pressed) -> None:
        pane = self
        index = pane.selected_index()
        if pane.program is None or index is None:
            return
        wps = list(pane.program.waypoints)
        bid = event.button.id
        if bid == "wp-delete":
            removed = wps.pop(index)
            self._send_program(replace(pane.program, waypoints=tuple(wps)), f"delete {removed.name!r}")
            return
        other = index - 1 if bid == "wp-up" else index + 1
        if not 0 <= other < len(wps):
            return
        wps[index], wps[other] = wps[other], wps[index]
        new = replace(pane.program, waypoints=tuple(wps))
        pane.set_program(new, keep_row=other)
        self._send_program(new, f"move {wps[other].name!r} to {other}")

    @on(Button.Pressed, "#wp-edit")
    def _edit_waypoint(self) -> None:
        pane = self
        index = pane.selected_index()
        if pane.program is None or index is None:
            return
        program = pane.program

        def done(wp: Any) -> None:
            if wp is not None:
                wps = list(program.waypoints)
                wps[index] = wp
                self._send_program(replace(program, waypoints=tuple(wps)), f"edit {wp.name!r}")

        self.app.push_screen(WaypointEditScreen(program.waypoints[index], program.frame), done)

    @on(Button.Pressed, "#wp-goto, #pb-run, #pb-pause, #pb-resume, #pb-step, #pb-abort")
    def _playback(self, event: Button.Pressed) -> None:
        bid = event.button.id or ""
        if bid == "wp-goto":
            index = self.selected_index()
            if index is not None:
                self.post_message(SendCommand("goto", {"index": index}, note=f"go to waypoint {index}"))
            return
        name = {"pb-run": "run", "pb-pause": "pause", "pb-resume": "resume", "pb-step": "step_next"}.get(bid, "abort")
        self.post_message(SendCommand(name, {}, note=f"program {name}"))

    @on(Button.Pressed, "#prog-save, #prog-load")
    def _file(self, event: Button.Pressed) -> None:
        pane = self
        path = pane.path()
        if not path:
            self.post_message(Note("type a program file path first", "warning"))
            return
        try:
            if event.button.id == "prog-save":
                if pane.program is None:
                    self.post_message(Note("no program to save", "warning"))
                    return
                save_program(pane.program, Path(path))
                self.post_message(Note(f"saved {len(pane.program)} waypoints to {path}"))
            else:
                program = load_program(Path(path))
                self._send_program(program, f"loaded {path} ({len(program)} waypoints)")
        except (ProgramError, OSError) as exc:
            self.post_message(Note(str(exc), "fault"))
            self.app.notify(str(exc), title="program file", severity="error", markup=False)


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
