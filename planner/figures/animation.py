"""Pictures of the robot climbing: animations (GIF, MP4, HTML player) and stroboscopic snapshots.

Everything drawn comes from the model's [drawing] section (planner.figures.scene): bodies and
links, springs as zigzags, discs, the walls or ground at their true size, the active contact
points with the force of the environment on the robot as an arrow (from the phase's
contact-force function), the trail of the body's path, the time and the height. The run is
either N leaps of the model's gait (from the period-1 fixed point of its first section when
there is one) or a verified plan (a `climb plan --json` file), re-simulated leap by leap as its
verification ran it (planner.planning.replay), with the walls changing width at their heights.

The output is chosen by the file suffix: .gif (pillow), .mp4 (ffmpeg, when it is on PATH) or
.html (matplotlib's JavaScript player). `animate` is the one entry point of `climb animate`.
"""
from __future__ import annotations

from . import style  # noqa: F401  (shared rcParams, Agg backend)

import json  # noqa: E402
import math  # noqa: E402
import shutil  # noqa: E402
from pathlib import Path  # noqa: E402

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation as mpl_animation  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
from matplotlib.patches import Circle, FancyArrowPatch, Polygon, Rectangle  # noqa: E402

from ..planning.replay import replay_plan  # noqa: E402
from ..sim.model import ModelError, load_model  # noqa: E402
from ..sim.poincare import NoOrbit, Section, poincare_map  # noqa: E402
from ..sim.progress import Progress  # noqa: E402
from ..sim.shooting import default_guesses, find_fixed_point  # noqa: E402
from .scene import BIG, Drawing, RunInfo, Scene, pieces_of  # noqa: E402

MOVIE_SUFFIXES = (".gif", ".mp4", ".html")
STILL_SUFFIXES = (".png", ".pdf", ".svg")
WALL_FILL, WALL_HATCH, WALL_EDGE = "#e3e3e3", "#a6a6a6", "#404040"
LINK, SPRING, MASS, JOINT_EDGE = "#1f4e79", "#2e7d32", "#1a1a1a", "#1f4e79"
BODY_FILL, CONTACT, FORCE, TRAIL = "#9ecae1", "#c62828", "#d84315", "#8c8c8c"


# -- drawing one frame ---------------------------------------------------------------------------
def zigzag(a, b, width, coils):
    """Points of a spring from a to b: straight ends, `coils` zigzags of amplitude width/2."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    length = float(np.hypot(*d))
    if length == 0.0:
        return np.vstack([a, b])
    u = d / length
    n = np.array([-u[1], u[0]])
    lead = 0.15
    s = np.linspace(lead, 1 - lead, 2 * coils + 1)
    side = np.zeros(len(s))
    side[1:-1:2], side[2:-1:2] = 1.0, -1.0
    body = a + np.outer(s * length, u) + np.outer(side * width / 2, n)
    return np.vstack([a, body, b])


class Painter:
    """The artists of one axes: the environment (static) and the robot (updated per frame)."""

    def __init__(self, ax, scene, view, force_scale, trail=None, labels=True):
        self.ax, self.scene, self.view, self.force_scale = ax, scene, view, force_scale
        self.dr = scene.drawing
        self.trail = trail
        ax.set_aspect("equal", adjustable="box")
        ax.grid(False)
        self._environment()
        d = self.dr.desc
        self.polys = [ax.add_patch(Polygon(np.zeros((3, 2)), closed=True, fc=BODY_FILL, ec=LINK, lw=1.2, zorder=3))
                      for _ in d["polygons"]]
        self.links = [ax.plot([], [], color=LINK, solid_capstyle="round", zorder=4)[0] for _ in d["links"]]
        self.springs = [ax.plot([], [], color=SPRING, lw=1.4, solid_joinstyle="miter", zorder=4)[0]
                        for _ in d["springs"]]
        self.discs = [ax.add_patch(Circle((0, 0), 1.0, fc=MASS if dc["kind"] == "mass" else "white",
                                          ec="white" if dc["kind"] == "mass" else JOINT_EDGE, lw=1.0,
                                          zorder=5 if dc["kind"] == "mass" else 6)) for dc in d["discs"]]
        self.trail_line = ax.plot([], [], color=TRAIL, lw=0.9, ls="--", zorder=2)[0]
        self.contact_dots = ax.plot([], [], "o", ms=5, mfc=CONTACT, mec="white", mew=0.8, zorder=7)[0]
        self.arrows = {c: ax.add_patch(FancyArrowPatch((0, 0), (0, 0), arrowstyle="-|>", mutation_scale=10,
                                                       color=FORCE, lw=1.6, zorder=8)) for c in d["contacts"]}
        # time and height above the axes (the title), where they never cover the robot
        self.text = ax.title if labels else None
        xlim, ylim = view.limits(0)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        self.ppm = None

    def _environment(self):
        ax, sc = self.ax, self.scene
        width = self.view.across[1] - self.view.across[0]
        far = BIG * width
        pieces = list(sc.environment)
        # the first and last pieces go on beyond the run
        pieces[0] = (-far if not np.isfinite(pieces[0][0]) else pieces[0][0] - far, pieces[0][1], pieces[0][2])
        pieces[-1] = (pieces[-1][0], far if not np.isfinite(pieces[-1][1]) else pieces[-1][1] + far, pieces[-1][2])
        pieces = [(lo if np.isfinite(lo) else -far, hi if np.isfinite(hi) else far, p) for lo, hi, p in pieces]
        surfaces = {}
        for lo, hi, p in pieces:
            for j, (xw, solid) in enumerate(self.dr.walls(p)):
                x0 = xw - far if solid == "left" else xw
                ax.add_patch(Rectangle((x0, lo), far, hi - lo, fc=WALL_FILL, ec=WALL_HATCH, hatch="////", lw=0,
                                       zorder=1))
                surfaces.setdefault(("w", j), []).extend([(xw, lo), (xw, hi)])
            for j, (yg, solid) in enumerate(self.dr.grounds(p)):
                y0 = yg - far if solid == "below" else yg
                ax.add_patch(Rectangle((lo, y0), hi - lo, far, fc=WALL_FILL, ec=WALL_HATCH, hatch="////", lw=0,
                                       zorder=1))
                surfaces.setdefault(("g", j), []).extend([(lo, yg), (hi, yg)])
        for (_kind, _j), pts in surfaces.items():
            xy = np.array(pts)
            ax.plot(xy[:, 0], xy[:, 1], color=WALL_EDGE, lw=1.3, zorder=2)

    def moving(self):
        """The artists that change from frame to frame."""
        out = self.polys + self.links + self.springs + self.discs + [self.trail_line, self.contact_dots]
        out += list(self.arrows.values())
        return out + ([self.text] if self.text is not None else [])

    def metres_to_points(self, metres):
        return max(metres * self.ppm * 72.0 / self.ax.figure.dpi, 0.6)

    def measure(self):
        """Pixels per metre of the axes (after the layout is fixed)."""
        tr = self.ax.transData
        self.ppm = float(abs(tr.transform((1.0, 0.0))[0] - tr.transform((0.0, 0.0))[0]))
        return self.ppm

    def draw(self, fr, k, info=""):
        ax, dr, d = self.ax, self.dr, self.dr.desc
        xlim, ylim = self.view.limits(k)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        P = {n: fr.points[i] for i, n in enumerate(dr.names)}
        for art, pg in zip(self.polys, d["polygons"]):
            art.set_xy(np.array([P[n] for n in pg["points"]]))
        for art, lk in zip(self.links, d["links"]):
            a, b = P[lk["from"]], P[lk["to"]]
            art.set_data([a[0], b[0]], [a[1], b[1]])
            art.set_linewidth(self.metres_to_points(dr.size(lk, fr.p)))
        for art, sg in zip(self.springs, d["springs"]):
            z = zigzag(P[sg["from"]], P[sg["to"]], dr.size(sg, fr.p), sg["coils"])
            art.set_data(z[:, 0], z[:, 1])
        for art, dc in zip(self.discs, d["discs"]):
            art.center = tuple(P[dc["at"]])
            art.set_radius(dr.size(dc, fr.p))
        if self.trail is not None:
            tt, xy = self.trail
            n = int(np.searchsorted(tt, fr.t, side="right"))
            self.trail_line.set_data(xy[:n, 0], xy[:n, 1])
        cts = np.array(list(fr.contacts.values())) if fr.contacts else np.zeros((0, 2))
        self.contact_dots.set_data(cts[:, 0], cts[:, 1])
        for name, art in self.arrows.items():
            f = fr.forces.get(name)
            if f is None or name not in fr.contacts or not self.force_scale or not np.all(np.isfinite(f)):
                art.set_visible(False)
                continue
            a = fr.contacts[name]
            art.set_positions(tuple(a), tuple(a + f * self.force_scale))
            art.set_visible(bool(np.hypot(*f) > 0))
        if self.text is not None:
            what = "height" if self.scene.along == "y" else "distance"
            parts = [f"t = {fr.t:.3f} s"] + ([f"{what} {fr.progress:+.3f} m"] if self.scene.has_progress else [])
            if self.scene.terrain:
                parts.append(f"{self.scene.terrain} = {self.scene.terrain_value(fr.p):.4g}")
            self.text.set_text(",  ".join(parts))


def force_scale(scene, frames, view):
    """Metres of arrow per newton: the largest force drawn spans 30 % of the view's width."""
    mags = [np.hypot(*f) for fr in frames for f in fr.forces.values() if np.all(np.isfinite(f))]
    fmax = max(mags, default=0.0)
    return 0.3 * (view.across[1] - view.across[0]) / fmax if fmax > 0 else 0.0, fmax


def _axes_labels(ax, scene, first=True):
    ax.set_xlabel("x [m]")
    if first:
        ax.set_ylabel("height y [m]" if scene.along == "y" and scene.has_progress else "y [m]")
    walls = scene.drawing.walls(scene.environment[0][2])
    if walls and scene.along == "y" and len(scene.environment) == 1:
        ax.set_xticks(sorted(x for x, _s in walls))
    else:
        ax.xaxis.set_major_locator(MaxNLocator(nbins=3))


def _figure(view, panel_width_in, panels=1, dpi=100, even=False):
    across = view.across[1] - view.across[0]
    ratio = view.length / across if view.along == "y" else across / view.length
    w_in, h_in = panel_width_in * panels + 0.9, panel_width_in * ratio + 0.75
    if even:    # H.264 wants even pixel sizes
        w_in = 2 * math.ceil(w_in * dpi / 2) / dpi
        h_in = 2 * math.ceil(h_in * dpi / 2) / dpi
    return plt.figure(figsize=(w_in, h_in), dpi=dpi)


# -- outputs ---------------------------------------------------------------------------------------
def frame_count(fps, duration):
    return max(1, int(round(fps * duration)))


def default_duration(scene):
    """Real time, but at least 3 s and at most 20 s of playback."""
    return min(max(scene.duration, 3.0), 20.0)


def write_animation(scene, path, fps=25.0, duration=None, dpi=100, panel_width_in=3.6, progress=True):
    """Write the animation; returns (frames drawn, the frame data, the painter's pixels per metre)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MOVIE_SUFFIXES:
        raise ModelError(f"--out {path}: unknown suffix '{path.suffix}' (valid: {', '.join(MOVIE_SUFFIXES)})")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise ModelError(f"--out {path}: an .mp4 needs ffmpeg, which is not on PATH; write a .gif or an .html")
    duration = default_duration(scene) if duration is None else duration
    n = frame_count(fps, duration)
    times = scene.frame_times(n)
    frames = scene.frames(times)
    follow = max(1, int(round(n * min(_leap_time(scene), scene.duration) / max(scene.duration, 1e-12))))
    view = scene.view(frames, follow_window=follow)
    fig = _figure(view, panel_width_in, dpi=dpi, even=suffix == ".mp4")
    ax = fig.add_subplot(111)
    fscale, fmax = force_scale(scene, frames, view)
    painter = Painter(ax, scene, view, fscale, trail=scene.trail())
    _axes_labels(ax, scene)
    if scene.title:
        fig.suptitle(scene.title, fontsize=9)
    speed = scene.duration / duration if duration > 0 else 1.0
    notes = [] if abs(speed - 1) < 0.02 else [f"playback x{speed:.2g}"]
    if fmax > 0:
        notes.append(f"arrow: contact force, max {fmax:.3g} N")
    if notes:
        ax.set_xlabel(ax.get_xlabel() + "\n" + "; ".join(notes), fontsize=8)
    info = ""
    ax.title.set_fontsize(8)
    fig.canvas.draw()
    painter.measure()
    painter.draw(frames[0], 0)          # the layout is made again with the first frame's texts
    fig.canvas.draw()
    fig.set_layout_engine("none")        # the axes stay put while the window scrolls
    painter.measure()
    bar = Progress(n, f"drawing {path.name}") if progress else None
    try:
        if suffix == ".html":
            def update(k):
                painter.draw(frames[k], k, info)
                if bar is not None:
                    bar.step()
                return []
            anim = mpl_animation.FuncAnimation(fig, update, frames=n, interval=1000.0 / fps, blit=False,
                                               repeat=False)
            path.write_text(anim.to_jshtml(fps=fps, default_mode="loop"))
        else:
            images = _render(fig, painter, frames, info, fixed=bool(np.ptp(view.centres) == 0.0),
                             step=bar.step if bar is not None else None)
            (_write_gif if suffix == ".gif" else _write_mp4)(path, images, fps)
    finally:
        if bar is not None:
            bar.close()
        plt.close(fig)
    return n, frames, painter.ppm


def _render(fig, painter, frames, info, fixed, step=None):
    """RGBA arrays of the frames. With a fixed window the background (walls, axes, labels) is
    drawn once and only the robot is drawn on it per frame (blitting)."""
    canvas, ax = fig.canvas, painter.ax
    moving = painter.moving()
    out = []
    if fixed:
        for art in moving:
            art.set_animated(True)
        canvas.draw()
        background = canvas.copy_from_bbox(fig.bbox)
    for k, fr in enumerate(frames):
        painter.draw(fr, k, info)
        if fixed:
            canvas.restore_region(background)
            for art in moving:
                ax.draw_artist(art)
        else:
            canvas.draw()
        out.append(np.array(canvas.buffer_rgba()))
        if step is not None:
            step()
    return out


def _write_gif(path, images, fps):
    """One palette for every frame (from a sample of them, so that colours that come and go, the
    force arrow, keep theirs), no dithering: small files without flicker."""
    from PIL import Image
    rgb = [Image.fromarray(np.ascontiguousarray(im[..., :3])) for im in images]
    sample = np.vstack([images[k][..., :3] for k in np.linspace(0, len(images) - 1, min(8, len(images))).astype(int)])
    palette = Image.fromarray(np.ascontiguousarray(sample)).quantize(colors=64, method=Image.Quantize.MEDIANCUT)
    frames = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in rgb]
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(round(1000.0 / fps)), loop=0)


def _write_mp4(path, images, fps):
    import subprocess
    h, w = images[0].shape[:2]
    cmd = [shutil.which("ffmpeg"), "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgba",
           "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-", "-vcodec", "libx264", "-pix_fmt", "yuv420p", str(path)]
    proc = subprocess.run(cmd, input=b"".join(im.tobytes() for im in images), capture_output=True)
    if proc.returncode != 0:
        err = (proc.stderr.decode(errors="replace").strip().splitlines() or ["no message"])[-1]
        raise ModelError(f"--out {path}: ffmpeg failed ({err})")


def write_snapshots(scene, path, panels=8, dpi=150, span=None, panel_width_in=1.45):
    """Stroboscopic frames side by side (as the thesis's image sequences, Fig 3.24, 3.28), equally
    spaced in time over `span` (default the whole run); returns (frame data, pixels per metre)."""
    path = Path(path)
    if path.suffix.lower() not in STILL_SUFFIXES:
        raise ModelError(f"--snapshots {path}: unknown suffix '{path.suffix}' (valid: {', '.join(STILL_SUFFIXES)})")
    t0, t1 = span if span is not None else (scene.t0, scene.t1)
    times = np.linspace(t0, t1, panels) if panels > 1 else np.array([t0])
    frames = scene.frames(times)
    view = scene.view(frames, follow_window=1, sizing=scene.frames(np.linspace(t0, t1, 200)))
    fig = _figure(view, panel_width_in, panels=panels, dpi=dpi)
    axes = fig.subplots(1, panels, squeeze=False)[0]
    fscale, fmax = force_scale(scene, frames, view)
    trail = scene.trail()
    painters = []
    for k, (ax, fr) in enumerate(zip(axes, frames)):
        pt = Painter(ax, scene, view, fscale, trail=trail, labels=False)
        _axes_labels(ax, scene, first=k == 0)
        ax.set_title(f"t = {fr.t:.3f} s", fontsize=8)
        painters.append(pt)
    if np.ptp(view.centres) == 0.0:
        for ax in axes[1:]:             # one window for all panels: one height scale
            ax.tick_params(labelleft=False)
    fig.canvas.draw()
    for k, (pt, fr) in enumerate(zip(painters, frames)):
        pt.measure()
        pt.draw(fr, k)
    what = "height" if scene.along == "y" else "distance"
    note = f"{scene.title}; " if scene.title else ""
    note += f"{panels} frames {((t1 - t0) / max(panels - 1, 1)) * 1e3:.0f} ms apart"
    if scene.has_progress:
        note += f"; {what} {frames[0].progress:+.3f} m to {frames[-1].progress:+.3f} m"
    if fmax > 0:
        note += f"; arrows: contact force (max {fmax:.3g} N)"
    # the note just above the panels (a suptitle would sit at the top of the unused height)
    fig.set_layout_engine("none")
    renderer = fig.canvas.get_renderer()
    top = max(ax.get_tightbbox(renderer).y1 for ax in axes) / fig.bbox.height
    fig.text(0.5, top + 0.01, note, ha="center", va="bottom", fontsize=8)
    fig.savefig(path, dpi=dpi, bbox_inches="tight", pad_inches=0.04)
    plt.close(fig)
    return frames, painters[0].ppm


def _leap_time(scene):
    """Mean duration between the run's stop events (a leap), for the camera's smoothing."""
    return getattr(scene, "leap_time", None) or scene.duration


# -- runs --------------------------------------------------------------------------------------------
def leaps_scene(model, p, leaps=4, strict_entry=None):
    """The model's gait over `leaps` leaps from the period-1 fixed point of its first section.

    strict_entry None: the unilateral contact, and when it has no period-1 gait the thesis's
    reading (a stance may begin with the normal force pulling), as the main job does; without a
    gait in either, from the best point of the section's search box."""
    sections = list(model.desc.get("section_order") or model.desc["sections"])
    if not sections:
        raise ModelError(f"model {model.name} has no Poincare section, so it has no leaps to animate "
                         "(the DTAR's contact simulation is drawn by climb simulate dtar --plot)")
    name = sections[0]
    section = Section(model, name)
    readings = [True, False] if strict_entry is None else [bool(strict_entry)]
    s0, reason = None, ""
    for strict in readings:
        try:
            s0 = find_fixed_point(model, name, p, strict_entry=strict).points[0]
        except (NoOrbit, np.linalg.LinAlgError, ArithmeticError) as exc:
            reason = reason or str(exc).split(": ")[-1]
            continue
        strict_entry = strict
        start = f"the period-1 gait (fixed point on section {name}" + \
                ("" if strict else ", the thesis's contact reading") + ")"
        break
    if s0 is None:
        strict_entry = readings[0]
        guesses = default_guesses(model, section, p)
        if not guesses:
            raise ModelError(f"no period-1 gait of {model.name} ({reason}), and no point of the {name} section's "
                             "search box completes a map")
        s0 = guesses[0]
        start = f"a point of the {name} search box (no period-1 gait: {reason})"
    res = poincare_map(model, section, s0, p, leaps=leaps, record=True, strict_entry=strict_entry)
    tr = res.trajectory
    pieces, _sign = pieces_of(_drawing(model), tr)
    done = [e for e in tr.events if e.guard in section.members]
    scene = Scene(model, pieces, environment=[(-np.inf, np.inf, np.asarray(p, float))],
                  title=f"{model.desc['title']}")
    scene.leap_time = (done[-1].t - scene.t0) / len(done) if done else scene.duration
    return scene, RunInfo(len(done), tr.outcome, start, {"section": name, "section_point": [float(v) for v in s0],
                                                         "message": tr.message})


def _drawing(model):
    return Drawing(model)


def plan_scene(model, data, progress=True):
    """A verified plan (the dict of a `climb plan --json` file), replayed leap by leap."""
    n = len((data.get("replay") or {}).get("leaps", [])) if isinstance(data, dict) else 0
    bar = Progress(n, "replaying the plan") if progress else None
    try:
        rp = replay_plan(model, data, progress=bar.step if bar is not None else None)
    finally:
        if bar is not None:
            bar.close()
    if not rp.leaps:
        raise ModelError("plan file: the plan has no leaps to draw")
    dr = _drawing(model)
    pieces, sign, t = [], 1.0, 0.0
    for lp in rp.leaps:
        shift = (0.0, lp.shift) if rp.coordinate == "y" else (lp.shift, 0.0)
        segs = [s for s in lp.trajectory.segments if len(s.t)]
        t_offset = t - float(segs[0].t[0]) if segs else t
        ps, sign = pieces_of(dr, lp.trajectory, t_offset=t_offset, sign=sign, shift=shift)
        pieces += ps
        t = float(ps[-1].t[-1]) if ps else t
    rec = data["replay"]
    terrain = (rec.get("terrain") or {}).get("parameter")
    scene = Scene(model, pieces, environment=rp.environment, terrain=terrain,
                  title=f"{model.desc['title']}: plan, {len(rp.leaps)} leaps")
    scene.leap_time = scene.duration / len(rp.leaps)
    path = data.get("path", [])
    return scene, RunInfo(len(rp.leaps), "completed", f"plan {' -> '.join(path)}",
                          {"height_gained": rp.leaps[-1].height_after - rp.leaps[0].height_before})


# -- the entry points ----------------------------------------------------------------------------
def _positive(name, v, high):
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ModelError(f"--{name}: '{v}' is not a number") from None
    if not (math.isfinite(v) and 0 < v <= high):
        raise ModelError(f"--{name} must be a number in (0, {high:g}], got {v:g}")
    return v


def animate(model, settings=None, leaps=None, plan=None, fps=25.0, duration=None, out=None, snapshots=None,
            panels=8, dpi=100, root=None, progress=True, thesis_contact=False):
    """`climb animate`: draw N leaps of a model's gait or a plan file's climb into `out` (.gif, .mp4,
    .html) and/or stroboscopic `snapshots` (.png, .pdf, .svg). Returns a report (a dict)."""
    if out is None and snapshots is None:
        raise ModelError("nothing to write: give --out FILE (.gif, .mp4, .html) and/or --snapshots FILE.png")
    fps = _positive("fps", fps, 120)
    duration = None if duration is None else _positive("duration", duration, 600)
    if not (isinstance(panels, int) and 1 <= panels <= 24):
        raise ModelError(f"--panels must be a whole number from 1 to 24, got {panels}")
    for flag, f, valid in (("out", out, MOVIE_SUFFIXES), ("snapshots", snapshots, STILL_SUFFIXES)):
        if f is not None and Path(f).suffix.lower() not in valid:
            raise ModelError(f"--{flag} {f}: unknown suffix '{Path(f).suffix}' (valid: {', '.join(valid)})")
        if f is not None and not Path(f).resolve().parent.is_dir():
            raise ModelError(f"--{flag} {f}: no such folder {Path(f).resolve().parent}")
    m = load_model(model, root=root) if isinstance(model, str) else model
    _drawing(m)          # a model without a [drawing] fails here, before any simulation
    if plan is not None:
        if settings:
            raise ModelError("--set does not apply with --plan: the plan's nodes carry their parameters")
        if leaps is not None:
            raise ModelError("give --leaps or --plan, not both")
        try:
            data = json.loads(Path(plan).read_text())
        except FileNotFoundError:
            raise ModelError(f"--plan {plan}: no such file") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ModelError(f"--plan {plan}: not a JSON plan file ({str(exc).splitlines()[0]})") from None
        scene, info = plan_scene(m, data, progress=progress)
    else:
        leaps = 4 if leaps is None else leaps
        if isinstance(leaps, bool) or not isinstance(leaps, int) or not 1 <= leaps <= 500:
            raise ModelError(f"--leaps must be a whole number from 1 to 500, got {leaps}")
        scene, info = leaps_scene(m, m.with_params(settings or {}), leaps, strict_entry=False if thesis_contact else None)
    report = {"model": m.name, "start": info.start, "leaps": info.leaps, "outcome": info.outcome,
              "simulated_time": scene.duration, **info.extra}
    if out is not None:
        n, _frames, _ppm = write_animation(scene, out, fps=fps, duration=duration, dpi=dpi, progress=progress)
        report.update({"out": str(out), "frames": n, "fps": fps, "duration": n / fps})
    if snapshots is not None:
        write_snapshots(scene, snapshots, panels=panels, dpi=max(dpi, 150))
        report.update({"snapshots": str(snapshots), "panels": panels})
    return report


def main_job_pictures(out_dir, dpi=80):
    """The main job's pictures: `dsac.gif` (4 leaps of the DSAC gait at the thesis's I1 = 1e-3,
    omega = 10, Fig 3.8a/3.12 period 1) and `dsac_snapshots.png` (8 frames over 2 leaps) in out_dir.
    Returns the paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    m = load_model("dsac")
    p = m.with_params({"I1": 1e-3, "omega": 10.0})
    scene, _info = leaps_scene(m, p, leaps=4)
    gif, png = out_dir / "dsac.gif", out_dir / "dsac_snapshots.png"
    write_animation(scene, gif, fps=20, dpi=dpi, progress=False)
    write_snapshots(scene, png, panels=8, dpi=150, span=(scene.t0, scene.t0 + 2 * scene.leap_time))
    return [str(gif), str(png)]
