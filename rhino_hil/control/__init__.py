"""The thesis controller, free of any link, loop or UI: kinematics, PI regulator, reference
model, impedance law (Fig. 4-2), force sensing, safety supervisor and the sourced defaults.

Layer rule (checked by import-linter): nothing here imports ``rhino_hil.link``,
``rhino_hil.loop``, ``rhino_hil.pendant`` or Textual.
"""
