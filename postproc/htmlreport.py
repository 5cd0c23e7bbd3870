"""The visual report: one self-contained HTML page (figures embedded as PNG) from a JSON report.

    postproc convert ... --report-html DIR        postproc report REPORT.json -o DIR

Figures (matplotlib, Agg backend, imported here only): the TCP path in 3D with the
robot's reach envelope; joint angles along the path against their limits; singularity
measures against their thresholds; the TCP speed along the path (programmed, and
achievable where the timing stage ran); compensation vectors and error histograms when a
calibration was applied; joint torques when given. Then a table of every flagged line
with its source text.
"""

from __future__ import annotations

import base64
import html
import io
import math
from pathlib import Path

import numpy as np

from postproc.kinematics import load_robot
from postproc.kinematics.frames import pose_from_xyzabc


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def _figures(report: dict) -> list[tuple[str, str]]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robot = load_robot(report["robot"]["id"])
    motions = report["motions"]
    n = len(motions)
    idx = np.arange(n)
    q = np.array([[np.nan if v is None else v for v in m["joints_deg"]] for m in motions]) if n else np.zeros((0, robot.n_axes))
    out: list[tuple[str, str]] = []

    # 1. the TCP path in the robot base, with the reach envelope
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    if n:
        tools = [pose_from_xyzabc(t["xyzabc"]) for t in report["tools"]] or [np.eye(4)]
        tool_of = np.array([m["tool"] for m in motions])
        ok = np.isfinite(q).all(axis=1)
        flange = robot.fk(np.radians(np.where(ok[:, None], q, 0.0)))
        tcp = np.einsum("nij,njk->nik", flange, np.stack([tools[t] for t in tool_of]))[:, :3, 3]
        tcp[~ok] = np.nan
        flagged = np.array([bool(m["flags"]) for m in motions])
        ax.plot(tcp[:, 0], tcp[:, 1], tcp[:, 2], lw=0.8, color="tab:blue", label="TCP path")
        if flagged.any():
            ax.scatter(tcp[flagged, 0], tcp[flagged, 1], tcp[flagged, 2], color="tab:red", s=12, label="flagged")
    if robot.opw is not None:
        p = robot.opw
        reach = p.c2 + math.hypot(p.a2, p.c3) + p.c4
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 36), np.linspace(0, np.pi, 18))
        ax.plot_wireframe(p.a1 + reach * np.cos(u) * np.sin(v), reach * np.sin(u) * np.sin(v),
                          p.c1 + reach * np.cos(v), color="0.8", lw=0.3, label="reach envelope (wrist + flange)")
    ax.set_xlabel("x mm")
    ax.set_ylabel("y mm")
    ax.set_zlabel("z mm")
    ax.legend(loc="upper left", fontsize=8)
    out.append(("Toolpath and reach envelope (robot base frame)", _png(fig)))

    # 2. joints against their limits
    fig, axes = plt.subplots(robot.n_axes, 1, figsize=(9, 1.6 * robot.n_axes), sharex=True)
    lim = np.degrees(robot.limits_rad)
    for j, axj in enumerate(np.atleast_1d(axes)):
        axj.plot(idx, q[:, j] if n else [], lw=0.8)
        axj.axhline(lim[j, 0], color="tab:red", lw=0.8)
        axj.axhline(lim[j, 1], color="tab:red", lw=0.8)
        axj.set_ylabel(f"{robot.joint_names[j]} °")
    np.atleast_1d(axes)[-1].set_xlabel("motion")
    out.append(("Joint angles against the limits", _png(fig)))

    # 3. singularity measures against the thresholds
    settings = report["settings"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 5), sharex=True)
    for axk, key, thr, unit in zip(axes, ("wrist_deg", "shoulder_mm", "elbow_deg"), (settings["wrist_deg"], settings["shoulder_mm"], settings["elbow_deg"]), ("°", "mm", "°")):
        vals = np.array([np.nan if m["margins"][key] is None else m["margins"][key] for m in motions])
        axk.plot(idx, vals, lw=0.8)
        axk.axhline(thr, color="tab:red", lw=0.8, ls="--")
        axk.set_ylabel(f"{key.split('_')[0]} {unit}")
    axes[-1].set_xlabel("motion")
    out.append(("Singularity measures (red: thresholds)", _png(fig)))

    # 4. speed along the path
    fig, ax = plt.subplots(figsize=(9, 2.5))
    prog = np.array([np.nan if m["vel_cp"] is None else m["vel_cp"] for m in motions])
    ax.step(idx, prog, where="post", label="programmed $VEL.CP")
    if n and "achievable_vel_cp" in motions[0]:
        ach = np.array([np.nan if m.get("achievable_vel_cp") is None else m["achievable_vel_cp"] for m in motions])
        ax.step(idx, ach, where="post", label="achievable")
    ax.set_ylabel("m/s")
    ax.set_xlabel("motion")
    ax.legend(fontsize=8)
    out.append(("TCP speed along the path", _png(fig)))

    # 4b. clearance to the cell, when a cell geometry was checked
    if n and "min_clearance_mm" in motions[0]:
        clear = np.array([np.nan if m["min_clearance_mm"] is None else m["min_clearance_mm"] for m in motions])
        fig, ax = plt.subplots(figsize=(9, 2.5))
        ax.plot(idx, clear, lw=0.8)
        ax.axhline(0.0, color="tab:red", lw=0.8)
        ax.set_ylabel("min clearance mm")
        ax.set_xlabel("motion")
        out.append(("Clearance to the cell (red: contact)", _png(fig)))

    # 5. compensation, when a calibration was applied
    if n and "correction_mm" in motions[0]:
        corr = np.array([np.nan if m["correction_mm"] is None else m["correction_mm"] for m in motions])
        fig, axes = plt.subplots(1, 2, figsize=(9, 2.8))
        axes[0].plot(idx, corr, lw=0.8)
        axes[0].set_ylabel("correction mm")
        axes[1].hist(corr[np.isfinite(corr)], bins=30)
        axes[1].set_xlabel("correction mm")
        out.append(("Compensation", _png(fig)))

    # 6. torques, when given
    if n and "tau" in motions[0]:
        tau = np.array([m["tau"] for m in motions], dtype=float)
        fig, ax = plt.subplots(figsize=(9, 3))
        for j in range(tau.shape[1]):
            ax.plot(idx, tau[:, j], lw=0.8, label=f"τ{j + 1}")
        ax.set_ylabel("N·m")
        ax.legend(fontsize=7, ncol=6)
        out.append(("Joint torques", _png(fig)))
    return out


def render_html(report: dict, source_text: str | None = None) -> str:
    """The page as text."""
    lines = source_text.split("\n") if source_text else []
    figs = _figures(report)
    rows = []
    for p in report["problems"]:
        src = lines[p["line"] - 1].rstrip("\r") if 0 < p["line"] <= len(lines) else p.get("source", "")
        rows.append(
            f"<tr class='{p['severity']}'><td>{p['line']}</td><td>{p['severity']}</td><td>{html.escape(p['flag'])}</td>"
            f"<td>{html.escape(p['message'])}</td><td><code>{html.escape(src)}</code></td></tr>"
        )
    summary = report["summary"]
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>postproc report: {html.escape(report['program'])}</title>",
        "<style>body{font-family:sans-serif;margin:2em;max-width:1100px} table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:3px 6px;font-size:13px} tr.error{background:#fdd} tr.warning{background:#ffd}"
        "img{max-width:100%} code{white-space:pre}</style></head><body>",
        f"<h1>{html.escape(report['program'])}</h1>",
        f"<p>robot <b>{html.escape(report['robot']['name'])}</b> ({html.escape(report['robot']['id'])}); "
        f"status <b>{summary['status']}</b>; {summary['motions']} motions, {summary['errors']} errors, "
        f"{summary['warnings']} warnings; postproc {html.escape(report['postproc'])}</p>",
    ]
    for title, data in figs:
        parts.append(f"<h2>{html.escape(title)}</h2><img alt='{html.escape(title)}' src='{data}'>")
    parts.append("<h2>Flagged lines</h2>")
    if rows:
        parts.append("<table><tr><th>line</th><th>severity</th><th>flag</th><th>message</th><th>source</th></tr>" + "".join(rows) + "</table>")
    else:
        parts.append("<p>No problems.</p>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def write_html(report: dict, outdir: str | Path, source_text: str | None = None) -> Path:
    """Write ``OUTDIR/report.html`` atomically; returns its path."""
    from postproc.pipeline import write_atomically

    target = Path(outdir) / "report.html"
    write_atomically({target: render_html(report, source_text).encode()})
    return target


def render_torques_html(report: dict, torques_csv: str | Path | None = None) -> str:
    """The page of a ``postproc torques --report R.json`` report: torques per joint along the
    path, torque ranges per joint per placement, and seed 001's comparison."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs: list[tuple[str, str]] = []
    if torques_csv is not None and Path(torques_csv).is_file():
        import pandas as pd

        df = pd.read_csv(torques_csv)
        fig, ax = plt.subplots(figsize=(9, 3.2))
        for j in range(1, 7):
            if f"tau{j}" in df:
                ax.plot(df["t"], df[f"tau{j}"], lw=0.7, label=f"A{j}")
        ax.set_xlabel("t s")
        ax.set_ylabel("process torque N·m")
        ax.legend(fontsize=7, ncol=6)
        figs.append(("Process torques per joint along the path (given placement)", _png(fig)))
    rows = [p for p in report.get("placements", []) if p.get("status") == "ok"]
    if rows:
        axes_names = list(rows[0]["torques"]["range"].keys())
        fig, ax = plt.subplots(figsize=(9, 3.2))
        width = 0.8 / len(rows)
        for k, p in enumerate(rows):
            ax.bar(np.arange(len(axes_names)) + k * width, [p["torques"]["range"][a] for a in axes_names], width,
                   label=f"{p['label']} ({p['distance_mm']:.0f} mm)")
        ax.set_xticks(np.arange(len(axes_names)) + 0.4 - width / 2, axes_names)
        ax.set_ylabel("torque range N·m")
        ax.legend(fontsize=7)
        figs.append(("Torque range per joint per placement", _png(fig)))
    table = ["<table><tr><th>placement</th><th>status</th><th>distance mm</th>"
             + "".join(f"<th>{html.escape(a)} range N·m</th>" for a in (rows[0]["torques"]["range"] if rows else {})) + "</tr>"]
    for p in report.get("placements", []):
        ranges = p.get("torques", {}).get("range", {}) if p.get("status") == "ok" else {}
        dist = f"{p['distance_mm']:.1f}" if p.get("distance_mm") is not None else "–"
        table.append(f"<tr><td>{html.escape(str(p['label']))}</td><td>{html.escape(str(p['status']))}</td><td>{dist}</td>"
                     + "".join(f"<td>{v:.2f}</td>" for v in ranges.values()) + "</tr>")
    table.append("</table>")
    seed = report.get("seed_001", {})
    verdicts = "".join(
        f"<li>{html.escape(a['axis'])}: {html.escape(a['verdict'])} as the workpiece comes closer; "
        f"{'agrees' if a['agrees'] else 'does not agree'} with seed 001</li>" for a in seed.get("axes", [])
    )
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>postproc torques: {html.escape(report['program'])}</title>",
        "<style>body{font-family:sans-serif;margin:2em;max-width:1100px} table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:3px 6px;font-size:13px} img{max-width:100%}</style></head><body>",
        f"<h1>Joint torques: {html.escape(report['program'])}</h1>",
        f"<p>robot <b>{html.escape(report.get('robot_name', report['robot']))}</b>; {report['points']} points; "
        f"cycle time {report.get('cycle_time_s', 0):.1f} s</p>",
    ]
    for title, data in figs:
        parts.append(f"<h2>{html.escape(title)}</h2><img alt='{html.escape(title)}' src='{data}'>")
    parts += ["<h2>Placements</h2>", "".join(table)]
    if seed:
        parts += [f"<h2>Against seed 001</h2><p>{html.escape(seed.get('claim', ''))}</p><ul>{verdicts}</ul>"]
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
