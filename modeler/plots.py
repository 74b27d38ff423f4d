"""Plots of simulation results: PNG pages a person can read.

Figures are :class:`matplotlib.figure.Figure` objects drawn on their own Agg canvas when a
file is written (:func:`save`): pyplot is never imported and ``matplotlib.use`` never
called, so importing this module or plotting leaves the session's backend (a notebook's
inline one) as it was.

The generic plot (:func:`plot_result`, written by ``modeler simulate`` for models without
their own ``plot`` hook) groups the result's channels into pages of at most
:data:`MAX_PANELS` panels (a 2 x 3 grid, at most about 1100 px high): the bodies' CoG
paths at equal scale; bodies and elements, a panel per vector quantity of each (its
components as lines: x, y, z in the same colours throughout); the elastic coordinates of
each flexible body, labelled with their mode frequencies; the outputs, a panel each.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

MAX_PANELS = 6          # per page: 2 columns x 3 rows
PANEL_SIZE = (5.6, 2.9)  # [in] one panel of a grid
DPI = 110
#: at most this many lines in a panel keep a legend of their own
MAX_LEGEND = 12

#: names of the vector quantities of the results file's channels (their stems)
QUANTITIES = {"r": "position", "v": "velocity", "q": "unit quaternion p_WB",
              "angles": "Cardan angles z-y-x", "w": "angular velocity", "a": "acceleration",
              "alpha": "angular acceleration", "F": "force", "T": "torque",
              "d": "displacement"}
#: the frame a tail names
FRAMES = {"": "world", "_W": "world", "_B": "body axes"}
#: channel names of elastic coordinates and their rates (``BODY.e1``, ``BODY.e1_dot``):
#: drawn on the elastic pages, from the state
_ELASTIC = re.compile(r"^e\d+(_dot)?$")


# ------------------------------------------------------------------ figures
def figure(width: float, height: float):
    """A new Figure [in], not registered with pyplot (nothing to close)."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height))


def save(fig, path: Path, dpi: int = DPI) -> Path:
    """Write ``fig`` as PNG through an Agg canvas of its own (no global backend)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=dpi)
    return path


def colours(n: int) -> list:
    """``n`` distinct colours: tab10 up to 10, tab20 up to 20, else evenly spaced on turbo."""
    from matplotlib import colormaps

    if n <= 10:
        return [colormaps["tab10"](i) for i in range(n)]
    if n <= 20:
        return [colormaps["tab20"](i) for i in range(n)]
    return [colormaps["turbo"](v) for v in np.linspace(0.05, 0.95, n)]


def grid(n_panels: int, title: str = "", sharex: bool = True,
         xlabel: str | None = "time t [s]"):
    """A page of ``n_panels`` (<= :data:`MAX_PANELS`) panels, two columns from three on;
    returns (figure, the used axes in reading order). Unused cells are removed; the
    lowest panel of each column shows the x tick labels and ``xlabel``."""
    if not 0 < n_panels <= MAX_PANELS:
        raise ValueError(f"a page holds 1 to {MAX_PANELS} panels, got {n_panels}")
    ncols = 1 if n_panels <= 2 else 2
    nrows = math.ceil(n_panels / ncols)
    width = PANEL_SIZE[0] * ncols + (1.6 if ncols == 1 else 0.0)
    fig = figure(width, PANEL_SIZE[1] * nrows + 0.7)
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=sharex).reshape(-1)
    for ax in axes[n_panels:]:
        ax.remove()
    used = list(axes[:n_panels])
    layout(fig, nrows, ncols)
    for col in range(ncols):
        bottom = used[max(i for i in range(col, n_panels, ncols))]
        bottom.xaxis.set_tick_params(labelbottom=True)
        if xlabel:
            bottom.set_xlabel(xlabel)
    if title:
        fig.suptitle(title)
    return fig, used


#: margins of a grid page [in]: room for tick labels, y labels and the titles (fixed, so no
#: tight_layout pass, which measures every tick label again, is needed)
MARGINS = {"left": 1.0, "right": 0.2, "bottom": 0.55, "top": 0.62, "wspace": 1.1,
           "hspace": 0.62}


def layout(fig, nrows: int, ncols: int, top: float = MARGINS["top"]) -> None:
    """Place a grid of ``nrows`` x ``ncols`` panels with :data:`MARGINS` (``top`` [in]:
    the room above, for the title and a page legend)."""
    width, height = fig.get_figwidth(), fig.get_figheight()
    m = MARGINS
    panel_w = (width - m["left"] - m["right"] - (ncols - 1) * m["wspace"]) / ncols
    panel_h = (height - m["bottom"] - top - (nrows - 1) * m["hspace"]) / nrows
    fig.subplots_adjust(left=m["left"] / width, right=1 - m["right"] / width,
                        bottom=m["bottom"] / height, top=1 - top / height,
                        wspace=m["wspace"] / panel_w, hspace=m["hspace"] / panel_h)


def equal_aspect(ax) -> None:
    """Draw ``ax`` at equal scale on both axes (a circle looks round)."""
    ax.set_aspect("equal", adjustable="datalim")


def draw_lines(ax, t, lines: list[tuple[str, np.ndarray]], ylabel: str,
               palette: list | None = None, legend: bool = True) -> None:
    """Lines over time with distinct colours (``palette`` or :func:`colours`), a legend
    when there is more than one and ``legend`` (in columns beside many), a grid and the y
    label."""
    palette = palette or colours(len(lines))
    for (name, values), colour in zip(lines, palette):
        ax.plot(t, values, color=colour, lw=1.0, label=name)
    ax.set_ylabel(ylabel, fontsize="small")
    ax.grid(True, alpha=0.3)
    if not legend or len(lines) < 2:
        return
    if len(lines) > MAX_LEGEND:
        ax.legend(fontsize="xx-small", ncol=2, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        return
    # a band above the data holds the legend: it never hides a line (and "best", which
    # tests every vertex, costs seconds on long runs)
    ncol = min(4, len(lines))
    rows = math.ceil(len(lines) / ncol)
    low, high = ax.get_ylim()
    ax.set_ylim(low, high + (high - low) * 0.13 * rows)
    ax.legend(fontsize="x-small", ncol=ncol, loc="upper center", frameon=False,
              borderaxespad=0.2, handlelength=1.5, columnspacing=1.2)


def figure_legend(fig, ax) -> None:
    """One legend for the whole page of a :func:`grid`, below its title, from the lines of
    ``ax`` (every panel draws the same names in the same colours)."""
    handles, names = ax.get_legend_handles_labels()
    height = fig.get_figheight()
    fig.legend(handles, names, loc="upper center", ncol=min(len(names), 8), fontsize="small",
               bbox_to_anchor=(0.5, 1.0 - 0.36 / height), frameon=False)
    nrows, ncols = ax.get_subplotspec().get_gridspec().get_geometry()
    layout(fig, nrows, ncols, top=MARGINS["top"] + 0.3)


def label(name: str, unit: str) -> str:
    return f"{name} [{unit or '-'}]"


# ------------------------------------------------------------------ elastic coordinates
def modal_frequencies_hz(model) -> dict[str, np.ndarray]:
    """Per flexible body of ``model`` (a Model; None: none), the undamped frequency [Hz]
    of each elastic coordinate, sqrt(Ke_kk / Me_kk) / (2 pi), where its SID's coordinates
    are modal ((Ke, Me) diagonal); other bodies are left out."""
    from .flex.report import coordinate_frequencies_hz

    out = {}
    for body in getattr(model, "bodies", {}).values():
        sid = getattr(body, "sid", None)
        if sid is not None:
            freq = coordinate_frequencies_hz(sid)
            if freq is not None:
                out[body.name] = freq
    return out


def elastic_unit(model, body: str) -> str:
    """The unit of ``body``'s elastic coordinates: kg^0.5 m for mass-normalised modes
    (Me = I), else "1" (the SID's own scaling), as the results file has them."""
    sid = getattr(getattr(model, "bodies", {}).get(body), "sid", None)
    if sid is not None and np.allclose(sid.Me, np.eye(sid.nq), rtol=0, atol=1e-9):
        return "kg^0.5 m"
    return "1"


def hz(value: float) -> str:
    """A frequency [Hz] to three digits, without exponents: 13.1, 150, 1400."""
    return f"{value:.0f}" if value >= 100 else f"{value:.3g}"


def elastic_label(k: int, freq_hz: np.ndarray | None) -> str:
    """Elastic coordinate ``k`` (0-based) as the results file names it, ``e<k+1>``, with
    its mode frequency: ``e4 (42.2 Hz)``."""
    if freq_hz is None or k >= len(freq_hz):
        return f"e{k + 1}"
    return f"e{k + 1} ({hz(freq_hz[k])} Hz)"


def elastic_panels(q: np.ndarray, freq_hz: np.ndarray | None, unit: str,
                   most_per_panel: int = 7, pages: int = 1) -> list:
    """The elastic coordinates ``q`` (n, nq) as :class:`Panel` s of at most
    ``most_per_panel`` coordinates each, evenly filled (distinct colours within a panel,
    each coordinate labelled with its mode frequency), on at most ``pages`` pages; the
    coordinates left out are named in the last title."""
    nq = q.shape[1]
    shown = min(nq, most_per_panel * MAX_PANELS * pages)
    per_panel = math.ceil(shown / math.ceil(shown / most_per_panel))
    panels = []
    for start in range(0, shown, per_panel):
        ks = range(start, min(start + per_panel, shown))
        span = ""
        if freq_hz is not None and len(freq_hz) >= ks[-1] + 1:
            span = f", {hz(freq_hz[ks[0]])}-{hz(freq_hz[ks[-1]])} Hz"
        panels.append(Panel(f"elastic coordinates e{ks[0] + 1}-e{ks[-1] + 1}{span}",
                            label("e", unit),
                            [(elastic_label(k, freq_hz), q[:, k]) for k in ks]))
    if shown < nq:
        panels[-1].title += f" (e{shown + 1}-e{nq} not shown)"
    return panels


# ------------------------------------------------------------------ pages
@dataclass
class Panel:
    """One panel: a title, the y label and its lines (label, values over t)."""

    title: str
    ylabel: str
    lines: list = field(default_factory=list)


def write_pages(t, panels: list[Panel], path: Path, title: str,
                palette: list | None = None) -> list[Path]:
    """``panels`` against time ``t`` [s] on pages of :data:`MAX_PANELS`: page 1 is
    ``path``, page k ``<stem>_k.png``. ``palette``: the colours of every panel's lines in
    order, the same names in each, with one legend per page (default: distinct colours
    and a legend within each panel). Returns the files."""
    path = Path(path)
    pages = [panels[i:i + MAX_PANELS] for i in range(0, len(panels), MAX_PANELS)]
    written = []
    for number, page in enumerate(pages, 1):
        total = len(pages)
        fig, axes = grid(len(page), title if total == 1 else f"{title} ({number}/{total})")
        for ax, panel in zip(axes, page):
            draw_lines(ax, t, panel.lines, panel.ylabel, palette, legend=palette is None)
            ax.set_title(panel.title, fontsize="small")
        if palette is not None and len(page[0].lines) > 1:
            figure_legend(fig, axes[0])
        written.append(save(fig, page_path(path, number)))
    return written


def page_path(path: Path, number: int) -> Path:
    """Page ``number`` of the pages starting at ``path``: ``path``, then ``<stem>_2.png``."""
    path = Path(path)
    return path if number == 1 else path.with_name(f"{path.stem}_{number}{path.suffix}")


def channels(result) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Every channel the result has (its results file's: the default columns and the
    groups it logged) by name, and their units."""
    table = result.table()
    return dict(table.data), dict(table.units)


_COMPONENT = re.compile(r"^(?P<stem>.*?)(?P<axis>[xyz])(?P<tail>_[A-Za-z]+)?$")
_QUATERNION = re.compile(r"^q[0-3]$")
_ANGLES = ("roll", "pitch", "yaw")


def family(suffix: str) -> tuple[str, str]:
    """The vector quantity a channel's suffix (the name after ``owner.``) belongs to and
    its component: ``vx_B`` -> ("v_B", "x"), ``q2`` -> ("q", "q2"), ``roll`` ->
    ("angles", "roll"), ``link.Fz`` -> ("link.F", "z"); a scalar is its own family
    (``tension`` -> ("tension", ""))."""
    if _QUATERNION.match(suffix):
        return "q", suffix
    if suffix in _ANGLES:
        return "angles", suffix
    m = _COMPONENT.match(suffix)
    if m and m["stem"] and not m["stem"].endswith("_"):
        return m["stem"] + (m["tail"] or ""), m["axis"]
    return suffix, ""


def family_title(owner: str, key: str) -> str:
    """``link: CoG velocity (body axes)`` for owner ``link`` and family ``v_B``."""
    stem, tail = key, ""
    for t in ("_B", "_W"):
        if key.endswith(t):
            stem, tail = key[:-len(t)], t
    on, _, quantity = stem.rpartition(".")       # a reaction: "<body>.F"
    name = QUANTITIES.get(quantity, quantity)
    frame = FRAMES.get(tail, "")
    where = f" on {on}" if on else ""
    return f"{owner}: {name}{where}" + (f" ({frame})" if frame and quantity in QUANTITIES
                                         else "")


def group_panels(result, data: dict[str, np.ndarray], units: dict[str, str]):
    """The channels ``data`` (but t and the elastic coordinates) as panels by group:
    {"bodies": [...], "elements": [...], "outputs": [...]}. A body's or element's panel
    holds one vector quantity (its x, y, z components, a quaternion's four, the three
    Cardan angles) or one scalar; an output has a panel of its own; a channel named
    after no body or element is an output."""
    meta = result.meta
    bodies = {b.name for b in meta.bodies}
    elements = {e.name for e in (*meta.constraints, *getattr(meta, "forces", ()))}
    found: dict[str, dict[tuple[str, str], Panel]] = {"bodies": {}, "elements": {},
                                                      "outputs": {}}
    for name, values in data.items():
        owner, _, suffix = name.partition(".")
        if name == "t" or (owner in bodies and _ELASTIC.match(suffix)):
            continue
        group = ("bodies" if owner in bodies and suffix else
                 "elements" if owner in elements and suffix else "outputs")
        key, component = family(suffix) if group != "outputs" else (name, "")
        panel = found[group].get((owner, key))
        if panel is None:
            title = name if group == "outputs" else family_title(owner, key)
            quantity = title.partition(": ")[2] or title
            panel = found[group][(owner, key)] = Panel(
                title, label(quantity.split(" (")[0] if component else quantity,
                             units.get(name, "")))
        panel.lines.append((component or suffix or name, values))
    return {group: list(panels.values()) for group, panels in found.items()}


def body_paths(ax, result, palette) -> None:
    """The bodies' CoG paths in the world plane of their largest motion, at equal scale."""
    cols = result.columns()          # the default columns: every body's CoG position
    names = [b.name for b in result.meta.bodies]
    spans = [max(np.ptp(cols[f"{n}.r{a}"]) for n in names) for a in "xyz"]
    a, b = sorted(np.argsort(spans)[-2:])
    for name, colour in zip(names, palette):
        ax.plot(cols[f"{name}.r{'xyz'[a]}"], cols[f"{name}.r{'xyz'[b]}"], color=colour,
                lw=1.0, label=name)
        ax.plot(cols[f"{name}.r{'xyz'[a]}"][0], cols[f"{name}.r{'xyz'[b]}"][0], "o",
                color=colour, ms=3)
    ax.set_xlabel(f"{'xyz'[a]} [m]", fontsize="small")
    ax.set_ylabel(f"{'xyz'[b]} [m]", fontsize="small")
    ax.set_title(f"CoG paths in the {'xyz'[a]}{'xyz'[b]} plane (equal scale, o: start)",
                 fontsize="small")
    ax.grid(True, alpha=0.3)
    equal_aspect(ax)
    if 1 < len(names) <= MAX_LEGEND:
        ax.legend(fontsize="x-small", loc="best")


def plot_result(result, path: Path, model=None) -> list[Path]:
    """The generic plot of ``result`` on pages: ``<stem>_paths.png`` (the CoG paths in the
    world plane of the largest motion, at equal scale), ``<stem>_bodies.png`` (a panel per
    body and vector quantity, its components as lines), ``<stem>_elements.png`` (the
    same per element, when the result has element channels),
    ``<stem>_elastic_<body>.png`` (per flexible body; its coordinates labelled with
    their mode frequencies if ``model``, the Model, is given), ``<stem>_outputs.png``
    (a panel per output); more pages of a group are ``..._2.png`` and on. ``path``:
    the name the stem comes from (``results.png``). Returns the files written."""
    path = Path(path)
    t, meta = result.t, result.meta
    status = "" if result.ok else " (FAILED: stopped early)"
    head = f"{meta.model}: {result.backend} runtime{status}"
    data, units = channels(result)
    groups = group_panels(result, data, units)
    written = []

    def stem(group: str) -> Path:
        return path.with_name(f"{path.stem}_{group}.png")

    fig = figure(7.5, 6.0)
    body_paths(fig.subplots(), result, colours(len(meta.bodies)))
    fig.suptitle(f"{head}: paths")
    fig.tight_layout()
    written.append(save(fig, stem("paths")))
    for group in ("bodies", "elements"):
        if groups[group]:
            written += write_pages(t, groups[group], stem(group), f"{head}: {group}")

    freqs = modal_frequencies_hz(model)
    for b in meta.bodies:
        if b.n_elastic:
            q = result.x[:, b.x[0] + 7:b.x[1]]
            panels = elastic_panels(q, freqs.get(b.name), elastic_unit(model, b.name))
            written += write_pages(t, panels, stem(f"elastic_{b.name}"),
                                   f"{head}: elastic coordinates of {b.name}")

    if groups["outputs"]:
        written += write_pages(t, groups["outputs"], stem("outputs"), f"{head}: outputs")
    return written
