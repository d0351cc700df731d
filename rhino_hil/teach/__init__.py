"""The controller application a person drives: :class:`~rhino_hil.teach.application.ImpedanceApp`
(jog, teach, playback, settings), its motions and trajectories, programs on disk and the run log."""
