"""The terminal teach pendant (Textual): ``rhino-hil`` / ``rhino-hil tui --port URL``.

Modules: :mod:`.app` (the Textual app), :mod:`.screens` (tabs and dialogs), :mod:`.program_pane` (the waypoint table),
:mod:`.widgets` (status bar, readouts, traces, log), :mod:`.jog` (autorepeat with a
release timeout), :mod:`.view` (snapshot -> display values), :mod:`.bridge` (the
command thread and device URLs), :mod:`.robust` (the chapter-3 verdict line),
:mod:`.cli` (the ``tui`` command).  Heavy imports stay in the submodules.
"""
