"""rhino-hil host: link, 1 kHz loop, impedance controller, analysis and teach pendant."""

__version__ = "0.1.0"
