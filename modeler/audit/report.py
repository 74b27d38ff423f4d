"""The audit report: Markdown with tables, PNG figures (heatmaps of the relative error per
Jacobian block, the step-size sweep, the simplified-Jacobian trajectory deviation) and JSON.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import LogNorm
from matplotlib.patches import Rectangle

from ..plots import figure, save
from .checker import REFERENCE_NAMES, AuditResult, Check

SCHEMA = "modeler-audit/1"
MEASURE = "max|a - b| / max(1, max|b|)  (a: structured, b: reference)"
FLOOR = 1e-17  # heatmap colour floor: exact agreement is drawn at this value


def _fmt(v: float) -> str:
    if v is None:
        return "–"
    if isinstance(v, float) and (math.isinf(v) or math.isnan(v)):
        return str(v)
    return "0" if v == 0 else f"{v:.2e}"


def _slug(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name)


# ---------------------------------------------------------------------- JSON
def _check_json(c: Check) -> dict:
    return {"block": c.block, "label": c.label, "reference": c.reference,
            "error": c.error if math.isfinite(c.error) else None, "tolerance": c.tolerance,
            "passed": c.passed, "informational": c.informational, "state": c.state,
            "entry": list(c.entry), "per_state": c.per_state, "note": c.note,
            "fd_steps": c.steps,
            "kind": c.kind_of_block}


def to_json(result: AuditResult, files: dict | None = None) -> dict:
    opt = result.options
    simplified = None
    if result.simplified is not None:
        traj = {k: v for k, v in result.simplified["trajectory"].items()
                if k not in ("t", "dx", "dz")}
        simplified = {"variant": result.simplified.get("variant", "simplified"),
                      "dropped": result.simplified["dropped"],
                      "one_step": result.simplified["one_step"], "trajectory": traj}
    return {
        "schema": SCHEMA,
        "model": result.model,
        "model_args": result.model_args,
        "passed": result.passed,
        "measure": MEASURE,
        "tolerances": {k: getattr(opt.tolerances, k) for k in ("ad", "fd", "sympy", "sum")},
        "options": {"t_end": opt.t_end, "h": opt.h, "n_trajectory": opt.n_trajectory,
                    "n_random": opt.n_random, "seed": opt.seed, "fd_step": opt.fd_step,
                    "fd_fallback_step": opt.fd_fallback_step},
        "states": [{"label": s.label, "t": s.t, "consistent": s.consistent}
                   for s in result.states],
        "elements": [{"name": e.name, "kind": e.kind, "category": e.category,
                      "bodies": e.bodies, "passed": e.passed, "sympy": e.sympy,
                      "blocks": [_check_json(c) for c in e.checks]} for e in result.elements],
        "failures": [{"element": c.element, "block": c.block, "reference": c.reference,
                      "error": c.error if math.isfinite(c.error) else None,
                      "tolerance": c.tolerance, "message": c.describe()}
                     for c in result.failures],
        "step_sweep": {"state": result.sweep_state, "h": list(opt.sweep),
                       "errors": result.sweep},
        "simplified": simplified,
        "files": files or {},
    }


# ---------------------------------------------------------------------- figures
def _restrict(c: Check):
    """Rows and columns where the block or its reference has entries."""
    sup = c.support if c.support is not None else np.ones_like(c.matrix)
    rows = np.where(np.any(sup > 0, axis=1))[0]
    cols = np.where(np.any(sup > 0, axis=0))[0]
    return rows, cols


def heatmap(element: str, checks: list[Check], path: Path, tolerances) -> Path | None:
    """One figure per element: a panel per block (rows) and reference (columns), laid out
    in inches from the label lengths (no automatic layout: fast and predictable)."""
    checks = [c for c in checks if c.matrix is not None and c.kind_of_block == "jacobian"
              and not c.informational and c.matrix.shape[1] > 1]
    if not checks:
        return None
    blocks = list(dict.fromkeys(c.block for c in checks))
    refs = list(dict.fromkeys(c.reference for c in checks))
    grid = {(c.block, c.reference): c for c in checks}
    shapes = {b: _restrict(next(c for c in checks if c.block == b)) for b in blocks}
    n_max = max(max(len(r), len(k)) for r, k in shapes.values())
    fs = 7.0 if n_max <= 24 else 5.5
    cell = 0.24 if n_max <= 24 else 0.17
    char = 0.6 * fs / 72.0
    row_lab = max((len(c.rows[r]) for c in checks for r in shapes[c.block][0]), default=4)
    col_lab = max((len(c.cols[k]) for c in checks for k in shapes[c.block][1]), default=4)
    left, bottom = char * row_lab + 0.45, char * col_lab + 0.45
    title_h, top, gap = 0.5, 0.75, 0.35
    widths = {b: max(1.2, cell * max(len(shapes[b][1]), 1)) for b in blocks}
    heights = {b: max(0.45, cell * max(len(shapes[b][0]), 1)) for b in blocks}
    w_panel = max(widths.values())
    W = len(refs) * (left + w_panel + gap) + 1.4
    W = max(W, 7.0)
    H = top + sum(title_h + heights[b] + bottom for b in blocks)
    fig = figure(W, H)
    vmax = max(1e-3, max(float(np.max(c.matrix, initial=0)) for c in checks) * 2)
    norm = LogNorm(vmin=FLOOR, vmax=vmax)
    cmap = colormaps["viridis"].with_extremes(bad="#dddddd")
    image = None
    y = H - top
    for b in blocks:
        rows, cols = shapes[b]
        y -= title_h + heights[b]
        for j, ref in enumerate(refs):
            c = grid.get((b, ref))
            x0 = j * (left + w_panel + gap) + left
            ax = fig.add_axes((x0 / W, y / H, widths[b] / W, heights[b] / H))
            if c is None:
                ax.axis("off")
                continue
            verdict = "ok" if c.passed else "FAILED"
            ax.set_title(f"{b} [{c.label}] vs {REFERENCE_NAMES[ref]}\nmax {_fmt(c.error)} "
                         f"(tol {c.tolerance:.0e}): {verdict}", fontsize=8,
                         color="black" if c.passed else "red")
            if not len(rows) or not len(cols):
                ax.set_xticks([])
                ax.set_yticks([])
                ax.text(0.5, 0.5, "identically zero", ha="center", va="center",
                        transform=ax.transAxes, fontsize=8)
                continue
            sub = c.matrix[np.ix_(rows, cols)]
            sup = c.support[np.ix_(rows, cols)] if c.support is not None else np.ones_like(sub)
            shown = np.ma.masked_where(sup == 0, np.maximum(sub, FLOOR))
            image = ax.imshow(shown, norm=norm, cmap=cmap, aspect="auto",
                              interpolation="nearest")
            for (r, k) in np.argwhere(sub > c.tolerance):
                ax.add_patch(Rectangle((k - 0.5, r - 0.5), 1, 1, fill=False,
                                           edgecolor="red", linewidth=1.5))
            ax.set_xticks(range(len(cols)))
            ax.set_xticklabels([c.cols[k] for k in cols], rotation=90, fontsize=fs)
            ax.set_yticks(range(len(rows)))
            ax.set_yticklabels([c.rows[r] for r in rows], fontsize=fs)
        y -= bottom
    fig.text(0.5, 1 - 0.12 / H, f"{element}: relative error per entry |a − b| / max(1, max|b|), "
             "max over the sampled states", ha="center", va="top", fontsize=10)
    fig.text(0.5, 1 - 0.4 / H, "rows: equation or generalized force [unit], columns: "
             "coordinate [unit]; grey: zero in both; red box: above tolerance",
             ha="center", va="top", fontsize=7.5)
    if image is not None:
        cax = fig.add_axes(((W - 0.9) / W, 0.5 * bottom / H, 0.16 / W,
                            (H - top - 0.5 * bottom) / H))
        cbar = fig.colorbar(image, cax=cax)
        cbar.set_label("relative error (log scale)", fontsize=8)
        cbar.ax.tick_params(labelsize=7)
        for tol, lab in ((tolerances.ad, "AD"), (tolerances.fd, "FD")):
            cbar.ax.axhline(tol, color="red", linewidth=1.5)
            cbar.ax.text(-0.3, tol, f"{lab} tol", transform=cbar.ax.get_yaxis_transform(),
                         va="center", ha="right", fontsize=6.5, color="red")
    path = Path(path)
    save(fig, path, dpi=100)
    return path


def sweep_plot(result: AuditResult, path: Path) -> Path | None:
    if not result.sweep:
        return None
    h = np.array(result.options.sweep)
    fig = figure(8.5, 5.2)
    ax = fig.subplots()
    for name, blocks in result.sweep.items():
        worst = np.max(np.array(list(blocks.values())), axis=0)
        ax.loglog(h, np.maximum(worst, FLOOR), marker="o", markersize=3, label=name)
    eps = np.finfo(float).eps
    ax.loglog(h, h ** 2, "k--", linewidth=1, label="∝ h² (truncation)")
    ax.loglog(h, eps / h, "k:", linewidth=1.2, label="∝ ε/h (round-off)")
    ax.axhline(result.options.tolerances.fd, color="red", linewidth=1, label="FD tolerance")
    ax.axvline(result.options.fd_step, color="grey", linewidth=1, label="h = √ε (the check)")
    ax.set_xlabel("relative step h (h_j = h · max(1, |v_j|)) [-]")
    ax.set_ylabel("max relative error over the element's blocks [-]")
    ax.set_ylim(FLOOR / 2, 10)
    ax.invert_xaxis()
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(f"{result.model}: central differences against the structured Jacobians\n"
                 f"(state {result.sweep_state})", fontsize=10)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    save(fig, path, dpi=100)
    return Path(path)


def trajectory_plot(result: AuditResult, path: Path) -> Path | None:
    traj = (result.simplified or {}).get("trajectory", {})
    if "t" not in traj:
        return None
    t, dx, dz = np.array(traj["t"]), np.array(traj["dx"]), np.array(traj["dz"])
    fig = figure(8, 4.8)
    axes = fig.subplots(2, 1, sharex=True)
    for ax, v, lab in ((axes[0], dx, "max_k |Δx_k| [m, -]"),
                       (axes[1], dz, "max_k |Δz_k| [m/s, rad/s]")):
        if np.any(v > 0):
            ax.semilogy(t, np.maximum(v, FLOOR))
        else:
            ax.plot(t, v)
            ax.text(0.5, 0.5, "no deviation: identical runs", transform=ax.transAxes,
                    ha="center")
        ax.set_ylabel(lab, fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[1].set_xlabel("time t [s]")
    fig.suptitle(f"{result.model}: {(result.simplified or {}).get('variant', 'simplified')} "
                 "minus full Jacobian run "
                 f"(h = {traj['h']:g} s)", fontsize=10)
    fig.tight_layout()
    save(fig, path, dpi=100)
    return Path(path)


# ---------------------------------------------------------------------- Markdown
def _element_table(e, fd_step: float) -> list[str]:
    lines = ["| block | meaning | reference | error | tolerance | worst at | entry (row, column) "
             "| |", "|---|---|---|---|---|---|---|---|"]
    for c in e.checks:
        mark = "info" if c.informational else ("ok" if c.passed else "**FAILED**")
        entry = f"{c.entry[0]}, {c.entry[1]}" if c.entry != ("", "") else ""
        lines.append(f"| {c.block} | {c.label} | {REFERENCE_NAMES[c.reference]} | "
                     f"{_fmt(c.error)} | {c.tolerance:.0e} | {c.state} | {entry} | {mark} |")
    notes = sorted({c.note for c in e.checks if c.note})
    fallback = sorted({f"{c.block} at {st}" for c in e.checks for st, h in c.steps.items()
                       if h != fd_step})
    if fallback:
        notes.append("round-off dominated the differences at h = √ε; the optimal central step "
                     "ε^(1/3) was used for: " + ", ".join(fallback))
    lines += [""] + [f"- {n}" for n in notes]
    return lines


def markdown(result: AuditResult, files: dict) -> str:
    opt = result.options
    tol = opt.tolerances
    verdict = "PASSED" if result.passed else "FAILED"
    args = ", ".join(f"{k}={v}" for k, v in result.model_args.items()) or "defaults"
    out = [f"# Jacobian audit: `{result.model}` ({args})", "",
           f"**Result: {verdict}** — {len(result.checks)} checks of {len(result.elements)} "
           f"elements at {len(result.states)} states.", ""]
    if result.failures:
        out += ["## Failures", ""] + [f"- {c.describe()}" for c in result.failures] + [""]
    out += [
        "Error measure per block: `max|a − b| / max(1, max|b|)` (a: structured analytic block, "
        "b: reference), the worst over the sampled states. Tolerances: full AD "
        f"{tol.ad:.0e}, central differences {tol.fd:.0e} (step h_j = √ε·max(1, |v_j|)), "
        f"SymPy {tol.sympy:.0e}, sum of elements {tol.sum:.0e}. See docs/audit.md.", "",
        "## States", "", f"{result.trajectory_note}; seed {opt.seed}.", "",
        "| state | t [s] | consistent |", "|---|---|---|"]
    out += [f"| {s.label} | {s.t:.4g} | {'yes' if s.consistent else 'no (perturbed)'} |"
            for s in result.states]
    out += ["", "## Summary per element", "",
            "| element | kind | worst vs AD | worst vs FD | SymPy | worst vs SymPy | result |",
            "|---|---|---|---|---|---|---|"]
    for e in result.elements:
        cells = []
        for ref in ("ad", "fd"):
            w = e.worst(ref)
            cells.append(f"{_fmt(w.error)} ({w.block})" if w else "–")
        ws = e.worst("sympy")
        sym = f"{_fmt(ws.error)} ({ws.block})" if ws else "–"
        if e.category == "model" and e.kind == "sum":
            w = e.worst("sum")
            cells = [f"Σ: {_fmt(w.error)} ({w.block})" if w else "–", "–"]
        out.append(f"| {e.name} | {e.kind} | {cells[0]} | {cells[1]} | {e.sympy} | {sym} | "
                   f"{'ok' if e.passed else '**FAILED**'} |")
    out += ["", "## Elements", ""]
    for e in result.elements:
        out += [f"### {e.name} ({e.kind}, {e.category})", ""]
        if e.bodies:
            out += [f"Bodies: {', '.join(e.bodies)}.", ""]
        out += _element_table(e, opt.fd_step) + [""]
        hm = files.get("heatmaps", {}).get(e.name)
        if hm:
            out += [f"![relative error of {e.name}]({hm})", ""]
    out += ["## Step-size sweep", "",
            f"Central differences at state {result.sweep_state}, for each relative step h: the "
            "largest error over each element's blocks. Truncation error falls as h², round-off "
            "grows as ε/h; the minimum lies near h ≈ ε^(1/3) ≈ 6e-6.", ""]
    hs = list(opt.sweep)
    out += ["| element | " + " | ".join(f"{h:.0e}" for h in hs) + " |",
            "|---|" + "---|" * len(hs)]
    for name, blocks in result.sweep.items():
        worst = np.max(np.array(list(blocks.values())), axis=0)
        best = int(np.argmin(worst))
        cells = [(f"**{_fmt(v)}**" if k == best else _fmt(v)) for k, v in enumerate(worst)]
        out.append(f"| {name} | " + " | ".join(cells) + " |")
    if files.get("sweep"):
        out += ["", f"![step-size sweep]({files['sweep']})"]
    out += [""] + _simplified_md(result, files)
    out += ["", "## How to read this report", "",
            "- *block*: K = ∂f/∂x, D = ∂f/∂z, A = ∂(Z z)/∂x (bodies), G = (∂g/∂x) Z, "
            "g_t = ∂g/∂u·du + ∂g/∂t, C = ∂(G z + g_t)/∂x, CZ = C·Z; chain-rule factors "
            "dd/dx, dd/dz (∂d/∂x, ∂d/∂z of the intermediate variables through the marker "
            "sensitivities), dL/dx (marker loads), and on the law's placeholders dL/dd (∂F/∂d), "
            "dL/dQ, dg/dQ.",
            "- *entry*: the row and column of the worst entry (coordinate names with units; "
            "rows of K and D are generalized forces in N or N m).",
            "- Heatmaps show the same relative error per entry (log colour scale, tolerances "
            "marked on the colour bar); grey entries are zero in both the block and its "
            "reference, red boxes exceed the tolerance.",
            "- `model (assembled)` checks the global kernels' matrices; `(all elements)` checks "
            "that the element contributions add up to them (nothing unaccounted for).",
            "- C is compared with AD and FD of the structured velocity constraint G z + g_t; "
            "against the global full-AD C_ad only in tangent directions (CZ), since the two "
            "differ in the radial quaternion directions (shown as *info*)."]
    return "\n".join(out) + "\n"


#: what each approximate Jacobian leaves out (docs/method.md §3)
VARIANT_TEXT = {
    "simplified": "drops the bodies' gyroscopic, Coriolis and centrifugal terms from K and D "
                  "(rigid: ∂(−ω×Jω)/∂ω; flexible: the SID inertial terms).",
    "modal": "is the simplified Jacobian, and element loads on flexible bodies enter K and D "
             "only through the bodies' reference frames: the elastic rows and columns keep "
             "only −Ke and −De.",
}


def _simplified_md(result: AuditResult, files: dict) -> list[str]:
    s = result.simplified
    if s is None:
        return []
    variant = s.get("variant", "simplified")
    what = VARIANT_TEXT.get(variant, "")
    out = [f"## {variant.capitalize()} Jacobian", "",
           f"`--jacobian {variant}` {what}", "",
           "### What it drops", "",
           f"‖J_full − J_{variant}‖_F / ‖J_full‖_F, the largest over the sampled states "
           "(blocks with no change are omitted).", "",
           "| element | block | dropped (relative) | dropped ‖ΔJ‖_F | ‖J_full‖_F |",
           "|---|---|---|---|---|"]
    changed = [r for r in s["dropped"] if r["dropped_norm"] > 0]
    for r in changed:
        out.append(f"| {r['element']} | {r['block']} | {_fmt(r['dropped_relative'])} | "
                   f"{_fmt(r['dropped_norm'])} | {_fmt(r['full_norm'])} |")
    if not changed:
        out.append("| (none) | | 0 | 0 | |")
    out += ["", "### One step against the converged implicit Euler step", "",
            "Error of one linearly implicit step (after the runtime's projection) against the "
            "implicit Euler step solved to round-off and projected the same way, at the "
            "consistent sampled states. Δx in m and - (quaternions), Δz in m/s and rad/s; "
            "*step* is the size of the step itself.", "",
            f"| state | h [s] | full Δx | full Δz | {variant} Δx | {variant} Δz | step Δx "
            "| step Δz | Newton its |", "|---|---|---|---|---|---|---|---|---|"]
    for r in s["one_step"]:
        if "error" in r:
            out.append(f"| {r['state']} | {r['h']:g} | {r['error']} | | | | | | |")
            continue
        out.append(f"| {r['state']} | {r['h']:g} | {_fmt(r['full_dx'])} | {_fmt(r['full_dz'])}"
                   f" | {_fmt(r['simplified_dx'])} | {_fmt(r['simplified_dz'])} | "
                   f"{_fmt(r['step_dx'])} | {_fmt(r['step_dz'])} | {r['newton_iterations']} |")
    tr = s["trajectory"]
    out += ["", "### Trajectory deviation", ""]
    if "max_dx" in tr:
        out += [f"{variant.capitalize()} against full Jacobian over t = 0 … {tr['t_end']:g} s "
                f"(h = {tr['h']:g} s, {tr['status']}): max |Δx| = {_fmt(tr['max_dx'])} "
                f"({_fmt(tr['relative_dx'])} of the largest excursion {_fmt(tr['motion_x'])}), "
                f"max |Δz| = {_fmt(tr['max_dz'])} ({_fmt(tr['relative_dz'])} of the largest "
                f"velocity {_fmt(tr['motion_z'])})."]
    else:
        out.append(tr.get("status", "not run"))
    if files.get("trajectory"):
        out += ["", f"![trajectory deviation]({files['trajectory']})"]
    return out


def write_report(result: AuditResult, out_dir: Path, json_path: Path | None = None) -> dict:
    """Write report.md, figures and the JSON; returns the paths written (strings)."""
    out_dir = Path(out_dir)
    (out_dir / "heatmaps").mkdir(parents=True, exist_ok=True)
    files: dict = {"heatmaps": {}}
    for e in result.elements:
        p = heatmap(e.name, e.checks, out_dir / "heatmaps" / f"{_slug(e.name)}.png",
                    result.options.tolerances)
        if p:
            files["heatmaps"][e.name] = str(p.relative_to(out_dir))
    p = sweep_plot(result, out_dir / "step_sweep.png")
    if p:
        files["sweep"] = p.name
    p = trajectory_plot(result, out_dir / "simplified_trajectory.png")
    if p:
        files["trajectory"] = p.name
    report = out_dir / "report.md"
    report.write_text(markdown(result, files), encoding="utf-8")
    json_path = Path(json_path) if json_path else out_dir / "audit.json"
    json_path.parent.mkdir(parents=True, exist_ok=True)
    written = {"report": str(report), "json": str(json_path), "directory": str(out_dir),
               **files}
    json_path.write_text(json.dumps(to_json(result, written), indent=2) + "\n",
                         encoding="utf-8")
    return written
