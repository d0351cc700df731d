"""``rhino-hil ports`` and ``rhino-hil info``: find Rhino boards and show what they report.

``ports`` lists the serial ports pyserial finds and, unless ``--no-probe``, sends
each a HELLO and marks those that answer INFO as Rhino boards.  ``info`` does the
handshake on one URL (any transport: a port path, ``spawn:``, ``spy:...``) and
prints the device description, as text or ``--json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from protocol.errors import RhinoHilError

__all__ = ["probe_port", "register", "run_info", "run_ports"]

PROBE_TIMEOUT_S = 0.3
"""How long ``ports`` waits for INFO per HELLO (a board answers within a millisecond)."""


def probe_port(url: str, timeout_s: float = PROBE_TIMEOUT_S) -> dict[str, Any]:
    """Say HELLO on ``url``; return ``{"rhino": bool, ...}`` with the INFO summary or the reason.

    Parameters
    ----------
    url
        Transport URL or port path.
    timeout_s
        Wait per HELLO in seconds (two HELLOs are sent).
    """
    from rhino_hil.link.session import Session
    from rhino_hil.link.transport import open_transport

    try:
        with Session(open_transport(url)) as session:
            device = session.handshake(timeout_s=timeout_s, attempts=2)
            low_latency = session.transport.describe().get("low_latency", "")
    except RhinoHilError as exc:
        return {"rhino": False, "reason": str(exc).splitlines()[0]}
    return {
        "rhino": True,
        "kind": device.kind.name.lower(),
        "serial": device.serial,
        "firmware": ".".join(map(str, device.firmware)),
        "protocol": f"{device.proto_version[0]}.{device.proto_version[1]}",
        "low_latency": low_latency,
    }


def run_ports(args: argparse.Namespace) -> int:
    """List serial ports and mark the Rhino boards among them."""
    from serial.tools import list_ports

    rows: list[dict[str, Any]] = []
    for port in sorted(list_ports.comports(), key=lambda p: p.device):
        row: dict[str, Any] = {
            "device": port.device,
            "description": port.description,
            "hwid": port.hwid,
        }
        if not args.no_probe:
            row.update(probe_port(port.device, args.timeout))
        rows.append(row)
    if args.json:
        json.dump(rows, sys.stdout, indent=2)
        print()
        return 0
    if not rows:
        print("no serial ports found (a virtual Rhino is reached with --port spawn:)")
        return 0
    for row in rows:
        mark = ""
        if row.get("rhino"):
            mark = f"  RHINO {row['kind']} {row['serial']} fw {row['firmware']} protocol {row['protocol']}"
        elif "reason" in row:
            mark = "  -"
        print(f"{row['device']:<24} {row['description']:<40}{mark}")
    return 0


def _info_text(description: dict[str, Any], transport: dict[str, Any], rtt_s: float) -> str:
    lines = [
        f"device     {description['kind']} {description['serial']}  firmware {description['firmware']}  "
        f"protocol {description['protocol']}{'  lockstep' if description['lockstep'] else ''}",
        f"transport  {transport.get('kind')} {transport.get('url')}"
        + (f"  low-latency: {transport['low_latency']}" if "low_latency" in transport else "")
        + (f"  device scheduling: {transport['device_scheduling']}" if "device_scheduling" in transport else ""),
        f"ping       {rtt_s * 1e6:.0f} us",
        f"rates      {', '.join(map(str, description['rates_hz']))} Hz; voltage limit "
        f"{description['voltage_limit_mv'] / 1000:.1f} V; watchdog default {description['watchdog_default_ms']} ms",
        "motors     " + "  ".join(f"{j['name']} {j['counts_per_rad']:.1f}/rad" for j in description["joints"]),
        "load cells " + "  ".join(
            f"{c['name']} {c['counts_per_gram']:.1f}/g ±{c['range_g']:.0f} g" for c in description["cells"]
        ),
    ]
    return "\n".join(lines)


def run_info(args: argparse.Namespace) -> int:
    """Handshake on ``--port`` and print INFO."""
    from rhino_hil.link.session import Session
    from rhino_hil.link.transport import open_transport

    with Session(open_transport(args.port)) as session:
        device = session.handshake()
        rtt_s = session.ping().rtt_s
        description = device.to_dict()
        transport = session.transport.describe()
    if args.json:
        json.dump({"device": description, "transport": transport, "ping_rtt_us": rtt_s * 1e6}, sys.stdout, indent=2)
        print()
    else:
        print(_info_text(description, transport, rtt_s))
    return 0


def register(subparsers: Any) -> None:
    """Add ``ports`` and ``info`` to the top-level parser."""
    ports = subparsers.add_parser("ports", help="list serial ports and mark those that answer HELLO")
    ports.add_argument("--no-probe", action="store_true", help="do not send HELLO, just list")
    ports.add_argument("--timeout", type=float, default=PROBE_TIMEOUT_S, metavar="S", help="wait per HELLO (s)")
    ports.add_argument("--json", action="store_true", help="machine-readable output")
    ports.set_defaults(func=run_ports)
    info = subparsers.add_parser("info", help="handshake with a device and print its INFO")
    info.add_argument("--port", default="spawn:", metavar="URL", help="port path or URL (default spawn:)")
    info.add_argument("--json", action="store_true", help="machine-readable output")
    info.set_defaults(func=run_info)
