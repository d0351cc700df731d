"""Write a run's report: the PNGs of :data:`~rhino_hil.report.figures.FIGURES` and one ``report.html``.

The HTML is self-contained (the PNGs are embedded as base64 ``data:`` URIs, the style sheet is
inline, nothing is fetched), so it can be mailed or attached to an issue on its own.  Its summary
table shows the scenario, the program, the outcome, the gains of each segment and whether the
targets were met.
"""

from __future__ import annotations

import base64
import datetime
import html
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rhino_hil.errors import ReportError
from rhino_hil.report.data import CONTACT_THRESHOLD_G, RunData, load_run
from rhino_hil.report.figures import FIGURES, render_png

__all__ = ["HTML_NAME", "Report", "build_report", "prepare_dir", "summary_rows"]

HTML_NAME = "report.html"


@dataclass(frozen=True)
class Report:
    """What :func:`build_report` wrote."""

    directory: Path
    html: Path
    pngs: tuple[Path, ...]


def _fmt(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "–"
        return f"{value:.4g}" if abs(value) < 1e4 else f"{value:.0f}"
    if isinstance(value, list | tuple):
        return ", ".join(_fmt(v) for v in value)
    return str(value)


def summary_rows(run: RunData) -> list[tuple[str, str]]:
    """The summary table as (label, value) rows, in page order."""
    info, meta, log = run.info, run.meta, run.log
    rows: list[tuple[str, str]] = []
    scen = info.get("scenario") or {}
    if scen:
        rows.append(("scenario", f"{scen.get('scenario')}: {scen.get('description', '')}"))
        rows.append(("scene, seed, impedance", f"{scen.get('scene')}, {scen.get('seed')}, {scen.get('impedance')}"))
    prog = run.program
    if prog:
        rows.append(("program", f"{prog.get('name')} ({len(prog.get('waypoints') or [])} waypoints, "
                                f"{prog.get('frame')} frame) {prog.get('description', '')}"))
    scene = info.get("scene") or {}
    if scene and not scen:
        rows.append(("scene, seed", f"{scene.get('name')}, {scene.get('seed')} (virtual Rhino)"))
    if info.get("port"):
        rows.append(("device URL", str(info["port"])))
    dev = meta.get("device") or {}
    if dev:
        rows.append(("device", f"{dev.get('kind')} {dev.get('serial')} firmware {dev.get('firmware')}"
                               f"{' lockstep' if dev.get('lockstep') else ''}"))
    t = run.t_s
    rows.append(("log", f"{run.path.name}: {len(log)} cycles, device time {t[0]:.3f} to {t[-1]:.3f} s"
                        f"{f', {log.truncated_rows} cut-off row dropped' if log.truncated_rows else ''}"))
    for i, r in enumerate(info.get("runs") or [], start=1):
        label = "outcome" if len(info["runs"]) == 1 else f"outcome, run {i}"
        reached = r.get("waypoints_reached") or []
        rows.append((label, f"{r.get('state')} after {_fmt(r.get('duration_s'))} s; "
                            f"{len(reached)} waypoints reached; trip: {r.get('trip') or 'none'} "
                            f"{r.get('trip_detail') or ''}".rstrip()))
    if not info.get("runs"):
        rows.append(("outcome", "not recorded (no .run.json beside the log)"))
    if run.trips:
        rows.append(("stops and trips", "; ".join(f"{tr.t_s:.3f} s {tr.text}" for tr in run.trips)))
    if run.normal_g is not None:
        contact = (log["contact_expected"] > 0) if run.has("contact_expected") else np.zeros(len(t), dtype=bool)
        f = run.normal_g[contact]
        rows.append(("peak pen force", f"{np.nanmax(run.normal_g):.1f} g along {run.normal_axis}"))
        if len(f):
            lost = float(np.mean(f < CONTACT_THRESHOLD_G)) * 100
            rows.append(("pen force in contact", f"min {f.min():.1f}, mean {f.mean():.1f}, max {f.max():.1f} g; "
                                                 f"below {CONTACT_THRESHOLD_G:g} g {lost:.1f} % of the time"))
    if math.isfinite(run.force_limit_g):
        rows.append(("supervisor force limit", f"{run.force_limit_g:g} g"))
    if scen:
        for key in ("lateral_rms_error_mm", "tracking_rms_error_mm", "contact_lost_fraction", "oscillating",
                    "oscillation_amplitude_g", "oscillation_frequency_hz", "pad_during_writing"):
            if key in scen:
                rows.append((key, _fmt(scen[key])))
        met = scen.get("targets_met")
        misses = scen.get("target_misses") or []
        note = f" (missed: {'; '.join(misses)})" if misses else ""
        if not str(scen.get("scenario", "")).startswith("writing"):
            note = " (this scenario sets no targets: it reports, see rhino_hil.headless.metrics.check_targets)"
        rows.append(("targets met", _fmt(met) + note))
    elif info.get("runs"):
        ok = all(r.get("finished") and not r.get("trip") for r in info["runs"])
        rows.append(("targets met", f"{_fmt(ok)} (a program run: finished without a trip)"))
    return rows


def gain_rows(run: RunData) -> tuple[list[str], list[list[str]]]:
    """The gains table: header and one row per waypoint (programmed stiffness, reported damping and P)."""
    prog = run.program or {}
    frame = str(prog.get("frame", run.info.get("frame") or "cylindrical"))
    axes = ("x", "y", "z") if frame == "cartesian" else ("r", "z", "psi")
    header = ["waypoint", "contact", "impedance", "preset"] + [f"K_{a}" for a in axes] + \
             [f"B_{a}" for a in axes] + [f"P_{a}" for a in axes]
    reported: dict[str, Any] = run.info.get("gains_by_waypoint") or {}
    out: list[list[str]] = []
    for wp in prog.get("waypoints") or []:
        name = str(wp.get("name", ""))
        rep = reported.get(name) or {}
        gains = rep.get("gains") or {}
        stiff = wp.get("stiffness") or [gains.get(a, {}).get("stiffness") for a in axes]
        damp = [gains.get(a, {}).get("damping") for a in axes]
        p_gain = wp.get("p_gain") or [gains.get(a, {}).get("p_gain") for a in axes]
        out.append([name, _fmt(bool(wp.get("contact"))), _fmt(bool(wp.get("impedance", True))),
                    str(wp.get("preset") or rep.get("preset") or "–"),
                    *(_fmt(v) for v in stiff), *(_fmt(v) for v in damp), *(_fmt(v) for v in p_gain)])
    return header, out


_STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1240px; color: #212121; }
h1 { font-size: 1.5em; margin-bottom: 0.2em; } h2 { font-size: 1.15em; margin-top: 1.6em; }
table { border-collapse: collapse; font-size: 0.9em; margin: 0.4em 0; }
td, th { border: 1px solid #cfd8dc; padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: #eceff1; } td.k { font-weight: 600; white-space: nowrap; background: #fafafa; }
.met { color: #1b5e20; font-weight: 700; } .miss { color: #b71c1c; font-weight: 700; }
figure { margin: 1.2em 0; } figcaption { font-size: 0.9em; color: #455a64; }
img { max-width: 100%; height: auto; border: 1px solid #eceff1; }
.small { font-size: 0.8em; color: #607d8b; }
"""


def render_html(run: RunData, pngs: list[tuple[str, str, bytes]]) -> str:
    """The report page with ``pngs`` ((name, caption, PNG bytes)) embedded."""
    esc = html.escape
    prog = run.program or {}
    scen = run.info.get("scenario") or {}
    title = f"Run report: {scen.get('scenario') or prog.get('name') or run.path.stem}"
    parts = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">', f"<title>{esc(title)}</title>",
        f"<style>{_STYLE}</style></head><body>", f"<h1>{esc(title)}</h1>",
        f'<p class="small">from {esc(str(run.path))}, written '
        f"{datetime.datetime.now(datetime.UTC).strftime('%Y-%m-%d %H:%M UTC')} by rhino-hil report</p>",
        "<h2>Summary</h2>", "<table>",
    ]
    for key, value in summary_rows(run):
        cls = ""
        if key == "targets met":
            cls = ' class="met"' if value.startswith("yes") else ' class="miss"'
        parts.append(f'<tr><td class="k">{esc(key)}</td><td{cls}>{esc(value)}</td></tr>')
    parts.append("</table>")
    header, rows = gain_rows(run)
    if rows:
        parts += ["<h2>Gains per waypoint</h2>",
                  '<p class="small">K stiffness (N/m, N m/rad for psi; – = rigid), B damping, P workspace gain. '
                  "K from the program; B and P as the host reported them when the playback reached the waypoint.</p>",
                  "<table><tr>" + "".join(f"<th>{esc(h)}</th>" for h in header) + "</tr>"]
        parts += ["<tr>" + "".join(f"<td>{esc(c)}</td>" for c in row) + "</tr>" for row in rows]
        parts.append("</table>")
    parts.append("<h2>Plots</h2>")
    for name, caption, data in pngs:
        b64 = base64.b64encode(data).decode("ascii")
        parts.append(f'<figure id="{esc(name)}"><img alt="{esc(caption)}" src="data:image/png;base64,{b64}">'
                     f"<figcaption>{esc(caption)} ({esc(name)}.png)</figcaption></figure>")
    events = [e for r in run.info.get("runs") or [] for e in r.get("events") or []]
    if events:
        parts += ["<h2>Events</h2>", "<table><tr><th>t (s)</th><th>level</th><th>text</th></tr>"]
        for ev in events[:200]:
            parts.append(f"<tr><td>{_fmt(ev.get('t_s'))}</td><td>{esc(str(ev.get('level')))}</td>"
                         f"<td>{esc(str(ev.get('text')))}</td></tr>")
        parts.append("</table>")
        if len(events) > 200:
            parts.append(f'<p class="small">{len(events) - 200} more events not shown</p>')
    parts.append("</body></html>\n")
    return "\n".join(parts)


def prepare_dir(out_dir: str | os.PathLike[str]) -> None:
    """Create ``out_dir`` if needed and check that it can be written.

    Raises
    ------
    ReportError
        It exists as a file, cannot be created, or is not writable.
    """
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise ReportError(f"cannot write the report to {out_dir}: it exists and is not a directory") from None
    except OSError as exc:
        raise ReportError(f"cannot write the report to {out_dir}: {exc.strerror or exc}") from exc
    if not os.access(out_dir, os.W_OK | os.X_OK):
        raise ReportError(f"cannot write the report to {out_dir}: permission denied")


def build_report(log_path: str | os.PathLike[str], out_dir: str | os.PathLike[str]) -> Report:
    """Read the run logged at ``log_path`` and write its PNGs and ``report.html`` into ``out_dir``.

    Raises
    ------
    FileFormatError
        The log cannot be read (see :func:`~rhino_hil.report.data.load_run`).
    ReportError
        ``out_dir`` cannot be created or written.
    """
    run = load_run(log_path)
    out = Path(out_dir)
    prepare_dir(out)
    rendered = [(spec.name, spec.caption, render_png(run, spec)) for spec in FIGURES]
    written: list[Path] = []
    try:
        for name, _, data in rendered:
            path = out / f"{name}.png"
            path.write_bytes(data)
            written.append(path)
        page = out / HTML_NAME
        page.write_text(render_html(run, rendered), encoding="utf-8")
    except OSError as exc:
        raise ReportError(f"cannot write the report to {out}: {exc.strerror or exc}") from exc
    return Report(directory=out, html=page, pngs=tuple(written))
