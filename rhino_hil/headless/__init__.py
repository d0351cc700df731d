"""Runs without a person: ``rhino-hil run`` (a program through the loop), the thesis
scenarios (``rhino-hil scenario``) and the metrics they are judged by."""
