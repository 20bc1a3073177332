"""``LOOP/report.html``: a corrective loop at a glance, every pass in one page.

The trend over the passes (measured, predicted before it was cut, the non-repeatable floor),
the gains each band took pass by pass, each pass's registration and the tool set its parts
show, its program, and a link to each pass's own page. Written by `tpkern loop status --html`
and after every `tpkern loop next`; read from the passes' ``report.json`` only.
"""
from __future__ import annotations

import json
from pathlib import Path

from .report import Page, write_report


def pass_reports(loop: Path) -> list:
    """(folder, report) of every pass with a report, in order."""
    found = []
    for folder in sorted(Path(loop).glob("pass-[0-9][0-9]")):
        record = folder / "report.json"
        if record.is_file():
            found.append((folder, json.loads(record.read_text())))
    return found


def trend_svg(rows: list) -> str:
    """Measured RMS, the prediction each pass made for the next, and the floor, nm."""
    from ..plots import _pyplot
    from .program import svg_text

    fig, ax = _pyplot().subplots(figsize=(7.0, 3.4))
    passes = [r["pass"] for r in rows]
    ax.semilogy(passes, [r["measured"] for r in rows], "o-", label="measured (in band)")
    predicted = [(r["pass"], r["predicted"]) for r in rows if r["predicted"] is not None]
    if predicted:
        ax.semilogy(*zip(*predicted), "s--", label="predicted before it was cut")
    ax.semilogy(passes, [r["floor"] for r in rows], ":", color="#888",
                label="non-repeatable floor")
    ax.set(xlabel="pass measured", ylabel="RMS nm", title="The loop's trend")
    ax.set_xticks(passes)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return svg_text(fig)


def _tool_set(record: dict) -> str:
    if not record or record.get("dx_um") is None:
        return (record or {}).get("not_fitted", "-")
    text = f"dx {record['dx_um']:+.3f} +/- {record['dx_sigma_um']:.3f} um"
    if record.get("dh_um") is not None:
        text += f", dh {record['dh_um']:+.3f} +/- {record['dh_sigma_um']:.3f} um"
    return text


def _registration(registrations: list) -> str:
    shown = []
    for r in registrations[:1]:  # the first measurement's; each pass page has them all
        for name in ("dx", "dy", "dz", "tilt_x", "tilt_y", "clocking"):
            p = r.get(name) or {}
            if p.get("observable"):
                shown.append(f"{name} {p['value']:.3g} +/- {p['u']:.2g} {p['unit']}")
    return "; ".join(shown) or "-"


def loop_overview(loop: Path) -> Path:
    """Write ``LOOP/report.html`` from the passes so far; returns its path."""
    loop = Path(loop)
    reports = pass_reports(loop)
    rows, predicted_before = [], None
    for folder, report in reports:
        if "gains" not in report:  # pass 0: its program only
            continue
        gains = report["gains"]
        rows.append({"pass": report["measured_pass"], "measured": report["measured_rms_nm"],
                     "predicted": predicted_before, "floor": gains["floor_rms_nm"],
                     "folder": folder, "report": report})
        predicted_before = gains.get("predicted_next_rms_nm")
    page = Page(f"Corrective loop: {len(reports)} pass(es)",  # no path: a copy, the same page
                inputs=[folder / "report.json" for folder, _ in reports],  # what it reads
                outputs=[folder / "report.html" for folder, _ in reports
                         if (folder / "report.html").exists()])
    page.facts = {"passes written": len(reports), "measured passes": len(rows)}
    if rows:
        page.facts["last measured RMS nm (in band)"] = round(rows[-1]["measured"], 3)
        page.facts["non-repeatable floor nm"] = round(rows[-1]["floor"], 3)
        page.figures.append(("The trend over the passes",
                             "Each pass's measured error in band, what the pass before it "
                             "predicted, and the floor of what does not repeat.",
                             trend_svg(rows)))
        bands = [b["wavelengths"] for b in rows[-1]["report"]["gains"]["bands"]]
        page.tables.append((
            "Measured, predicted and floor; the gains each band took",
            ["pass measured", "measured nm", "predicted nm", "floor nm", *bands,
             "flagged", "page"],
            [[r["pass"], r["measured"], "-" if r["predicted"] is None else r["predicted"],
              r["floor"], *[b["gain"] for b in r["report"]["gains"]["bands"]],
              "yes" if r["report"].get("flagged") else "no",
              f"{r['folder'].name}/report.html"] for r in rows]))
        page.tables.append((
            "Registration (first measurement) and the tool set, pass by pass",
            ["pass measured", "registration", "tool set"],
            [[r["pass"], _registration(r["report"].get("registration") or []),
              _tool_set(r["report"].get("tool_set"))] for r in rows]))
    programs = [(r.get("number", k), r.get("program") or (r if "file" in r else {}))
                for k, (_, r) in enumerate(reports)]  # pass 0's report is its program's
    page.tables.append(("The programs", ["pass", "program", "cycle s", "axes"],
                        [[number, p.get("file", "-"), p.get("cycle_s", "-"),
                          p.get("axes", "xzc")] for number, p in programs]))
    last_program = programs[-1][1] if programs else {}
    page.facts["last program"] = last_program.get("file", "-")
    return write_report(page, loop / "report.html")
