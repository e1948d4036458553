"""Pictures of the mechanism (issue 19): the drawing of the [drawing] section along simulated
runs, checked as geometry from data (not pixels) against the parameters themselves: in stance
the drawn contact lies on the wall within one pixel of the figure; the frame count is duration x
fps; the files open (pillow) with that many frames; a plan's walls change width at the terrain
file's heights; a user's own spec is drawn."""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from climb.modelgen.spec import SpecError, load_spec
from climb.planner.figures import animation as A
from climb.planner.figures.scene import Drawing
from climb.planner.sim.model import ModelError, load_model

ROOT = Path(__file__).resolve().parents[1]
DSAC_THESIS = {"I1": 1e-3, "omega": 10.0}        # Fig 3.8a / 3.12: the period-1 gait


@pytest.fixture(scope="module")
def dsac_scene(dsac):
    return A.leaps_scene(dsac, dsac.with_params(DSAC_THESIS), leaps=2)


@pytest.fixture(scope="module")
def parkourbot_scene(parkourbot):
    return A.leaps_scene(parkourbot, parkourbot.default_params(), leaps=2)


def _stance_on_walls(scene, frames, ppm, half_width, contact, inside):
    """Every stance frame has the contact within a pixel of x = -half_width or +half_width (both
    walls are used: the mirror flip is undone); the `inside` points stay between the walls."""
    walls_used = set()
    stance = [fr for fr in frames if contact in fr.contacts]
    assert len(stance) >= 2
    for fr in stance:
        x = fr.contacts[contact][0]
        side = np.sign(x)
        assert abs(abs(x) - half_width) * ppm < 1.0, (fr.t, x, half_width)
        walls_used.add(side)
        f = fr.forces[contact]
        assert f[0] * side <= 1e-9      # the wall pushes the robot away from itself (0 at release)
    assert walls_used == {-1.0, 1.0}
    idx = [scene.drawing.index[n] for n in inside]
    for fr in frames:
        assert np.all(np.abs(fr.points[idx, 0]) <= half_width * (1 + 1e-9) + 1.0 / ppm)


def test_dsac_tip_lies_on_the_wall_in_stance_within_a_pixel(dsac, dsac_scene, tmp_path):
    scene, info = dsac_scene
    assert info.outcome == "completed" and info.leaps == 2 and "period-1" in info.start
    n, frames, ppm = A.write_animation(scene, tmp_path / "dsac.gif", fps=12, duration=2.0, dpi=50, progress=False)
    assert n == 24 and ppm > 0
    d_wall = dsac.with_params(DSAC_THESIS)[dsac.param_index("d_wall")]
    # only the tip touches the walls in the model: the body may swing past them (Sec 3.1 has no
    # body-wall contact), and the drawing shows it
    _stance_on_walls(scene, frames, ppm, d_wall, "tip", inside=["tip"])
    # the leg is l1 long in every frame (tip to hinge)
    dr = Drawing(dsac)
    l1 = dsac.default_params()[dsac.param_index("l1")]
    for fr in frames:
        tip, hinge = fr.points[dr.index["tip"]], fr.points[dr.index["hinge"]]
        assert np.hypot(*(hinge - tip)) == pytest.approx(l1, rel=1e-12)


def test_parkourbot_foot_lies_on_the_wall_in_stance_within_a_pixel(parkourbot, parkourbot_scene, tmp_path):
    scene, info = parkourbot_scene
    assert info.outcome == "completed"
    n, frames, ppm = A.write_animation(scene, tmp_path / "pk.gif", fps=15, duration=2.0, dpi=50, progress=False)
    assert n == 30
    d = parkourbot.default_params()[parkourbot.param_index("d")]
    _stance_on_walls(scene, frames, ppm, d / 2, "foot", inside=["body", "left_foot", "right_foot"])


def test_gif_frame_count_is_duration_times_fps(dsac_scene, tmp_path):
    scene, _info = dsac_scene
    out = tmp_path / "a.gif"
    n, frames, _ppm = A.write_animation(scene, out, fps=10, duration=1.3, dpi=40, progress=False)
    assert n == 13 == len(frames)
    with Image.open(out) as im:
        assert im.n_frames == 13
        assert im.info["duration"] == 100          # ms per frame at 10 fps
    times = [fr.t for fr in frames]
    assert times[0] == pytest.approx(scene.t0) and times[-1] == pytest.approx(scene.t1)
    assert np.allclose(np.diff(times), (scene.t1 - scene.t0) / 12)


def test_html_holds_the_javascript_player_with_every_frame(dsac_scene, tmp_path):
    scene, _info = dsac_scene
    out = tmp_path / "a.html"
    n, _frames, _ppm = A.write_animation(scene, out, fps=5, duration=0.8, dpi=30, progress=False)
    text = out.read_text()
    assert n == 4
    assert "<script" in text and "anim" in text.lower()
    assert len(re.findall(r"data:image/png;base64", text)) == 4


def test_mp4_without_ffmpeg_is_a_clear_error(dsac_scene, tmp_path, monkeypatch):
    monkeypatch.setattr(A.shutil, "which", lambda name: None)
    with pytest.raises(ModelError, match="ffmpeg"):
        A.write_animation(dsac_scene[0], tmp_path / "a.mp4", fps=5, duration=0.4, dpi=30, progress=False)


@pytest.mark.skipif(A.shutil.which("ffmpeg") is None, reason="ffmpeg is not installed: .mp4 output needs it")
def test_mp4_with_ffmpeg_has_the_frames(dsac_scene, tmp_path):
    out = tmp_path / "a.mp4"
    A.write_animation(dsac_scene[0], out, fps=5, duration=0.8, dpi=40, progress=False)
    probe = subprocess.run([A.shutil.which("ffmpeg"), "-i", str(out), "-map", "0:v:0", "-c", "copy", "-f", "null", "-"],
                           capture_output=True, text=True)
    assert re.search(r"frame=\s*4\b", probe.stderr), probe.stderr[-400:]


def test_snapshots_have_the_requested_panels_equally_spaced(dsac_scene, tmp_path):
    scene, _info = dsac_scene
    out = tmp_path / "s.png"
    frames, ppm = A.write_snapshots(scene, out, panels=5, dpi=60)
    assert len(frames) == 5 and ppm > 0
    assert np.allclose(np.diff([fr.t for fr in frames]), scene.duration / 4)
    with Image.open(out) as im:
        w, h = im.size
    assert w > 3 * h            # side by side


def test_dtar_tube_and_body_from_the_parameters(dtar):
    dr = Drawing(dtar)
    p = dtar.default_params()
    d_wall, w, h = (p[dtar.param_index(n)] for n in ("d_wall", "w", "h"))
    assert sorted(x for x, _s in dr.walls(p)) == pytest.approx([0.0, d_wall])
    f = dtar.f("rotation_drawing")
    for theta in (0.0, 0.3, -0.7):
        P = np.array(f([theta, 0.0], p)).reshape(-1, 2)
        c, tr, br, bl = (P[dr.index[n]] for n in ("c", "top_right", "bottom_right", "bottom_left"))
        assert np.hypot(*(tr - c)) == pytest.approx(w) and np.hypot(*(bl - c)) == pytest.approx(h)
        assert np.hypot(*(br - c)) == pytest.approx(np.hypot(w, h))
        com = np.array(dtar.f("rotation_kinematics")([theta, 0.0], p)).ravel()[:2]
        assert np.allclose(P[dr.index["com"]], com)


def test_plan_replay_and_walls_changing_width_at_their_heights(parkourbot, tmp_path):
    from climb.planner.planning.graph import build_graph
    from climb.planner.planning.plan import parse_node, plan_sequence
    from climb.planner.planning.terrain import load_terrain
    tg = build_graph(parkourbot, "touchdown", ("psi0", [0.35, 0.5]), ("d", [0.35, 0.5167]), {"zeta0_hat": 0.85},
                     grid_shape=(8, 8), maps=3, erosion=1, check="simulation", workers=1, progress=False)
    seq = load_terrain(ROOT / "planner" / "terrains" / "parkourbot_narrowing.toml")
    pl = plan_sequence(tg, seq, parse_node(tg, "psi0=0.35,d=0.5167"))
    assert pl.found
    data = json.loads(json.dumps(pl.to_dict("parkourbot")))
    scene, info = A.plan_scene(parkourbot, data, progress=False)
    # the replay lands on the verification's heights (replay_plan checks each leap to 1e-6)
    assert info.leaps == pl.simulation["leaps"]
    assert info.extra["height_gained"] == pytest.approx(pl.simulation["height_gained"], abs=1e-6)
    n, frames, ppm = A.write_animation(scene, tmp_path / "run.gif", fps=8, duration=3.0, dpi=40, progress=False)
    stance = [fr for fr in frames if "foot" in fr.contacts]
    below = [fr for fr in stance if fr.progress < 1.2 - 0.2]
    above = [fr for fr in stance if fr.progress > 1.2 + 0.2]
    assert below and above
    for group, d in ((below, 0.5167), (above, 0.35)):
        for fr in group:
            assert abs(abs(fr.contacts["foot"][0]) - d / 2) * ppm < 1.0
    env = [(lo, hi, Drawing(parkourbot).walls(p)) for lo, hi, p in scene.environment]
    assert [(lo, hi) for lo, hi, _w in env] == [(0.0, 1.2), (1.2, 2.5)]
    assert sorted(x for x, _s in env[1][2]) == pytest.approx([-0.175, 0.175])
    # a plan file whose log does not match the generated functions is refused, not drawn wrong
    data["replay"]["leaps"][0]["height"] += 0.01
    with pytest.raises(ModelError, match="leap 1"):
        A.plan_scene(parkourbot, data, progress=False)
    del data["replay"]
    with pytest.raises(ModelError, match="replay"):
        A.plan_scene(parkourbot, data, progress=False)


PENDULUM = """
[model]
name = "pendulum"
[parameters]
m = { unit = "kg", default = 1.0, description = "bob mass", range = "(0, inf)" }
l = { unit = "m", default = 0.5, description = "length", range = "(0, inf)" }
g = { unit = "m/s^2", default = 9.81, description = "gravity", range = "[0, inf)" }
[coordinates]
theta = { unit = "rad", description = "angle from the downward vertical" }
[gravity]
g = "g"
[[bodies]]
name = "bob"
mass = "m"
com = ["l*sin(theta)", "-l*cos(theta)"]
[phases.swing]
max_duration = "20*sqrt(l/g)"
[guards.bottom]
phase = "swing"
expr = "theta"
direction = 1
next = "swing"
reset = "identity"
[resets.identity]
kind = "identity"
[sections.bottom]
guard = "bottom"
state = ["theta_dot"]
fixed = { theta = "0" }
search = { theta_dot = ["sqrt(g/l)", "1.5*sqrt(g/l)"] }
[scales]
length = "l"
time = "sqrt(l/g)"
mass = "m"
[groups]
[drawing]
[drawing.points]
pivot = ["0", "0"]
bob = "bob"
[[drawing.links]]
from = "pivot"
to = "bob"
[[drawing.discs]]
at = "bob"
"""


def _climb(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "climb.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


def test_a_users_own_spec_is_drawn(tmp_path):
    spec = tmp_path / "pendulum.toml"
    spec.write_text(PENDULUM)
    r = _climb("derive", str(spec), "--out", str(tmp_path / "gen"))
    assert r.returncode == 0, r.stderr
    r = _climb("animate", "pendulum", "--generated", str(tmp_path / "gen"), "--leaps", "1", "--fps", "5",
               "--duration", "1.2", "--dpi", "30", "--out", str(tmp_path / "p.gif"), "--json")
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["frames"] == 6 and rep["outcome"] == "completed"
    with Image.open(tmp_path / "p.gif") as im:
        assert im.n_frames == 6
    m = load_model("pendulum", root=tmp_path / "gen")
    scene, _info = A.leaps_scene(m, m.default_params(), leaps=1)
    dr = Drawing(m)
    for fr in scene.frames(scene.frame_times(20)):
        bob, pivot = fr.points[dr.index["bob"]], fr.points[dr.index["pivot"]]
        assert np.hypot(*(bob - pivot)) == pytest.approx(0.5, rel=1e-12)     # l
    # sizes left out are fractions of the length scale l
    assert dr.size(dr.desc["links"][0], m.default_params()) == pytest.approx(0.08 * 0.5)
    # a spec without a [drawing] derives as before and is refused by name when animated
    from climb.modelgen.emit import write_spec
    bare = tmp_path / "bare.toml"
    bare.write_text(PENDULUM.split("[drawing]")[0].replace('name = "pendulum"', 'name = "bare"'))
    write_spec(bare, tmp_path / "gen")
    assert "drawing" not in json.loads((tmp_path / "gen" / "bare" / "model.json").read_text())
    with pytest.raises(ModelError, match=r"no \[drawing\] section"):
        A.animate("bare", root=tmp_path / "gen", out=str(tmp_path / "b.gif"))


@pytest.mark.parametrize("args, words", [
    (["dsac", "--out", "a.avi"], ["unknown suffix", ".avi"]),
    (["dsac", "--out", "a.gif", "--fps", "x"], ["--fps", "expected a number"]),
    (["dsac", "--out", "a.gif", "--duration", "-2"], ["--duration"]),
    (["parkourbot", "--plan", "missing.json", "--out", "a.gif"], ["missing.json", "no such file"]),
    (["parkourbot", "--plan", "plan.json", "--leaps", "2", "--out", "a.gif"], ["not allowed"]),
    (["dsac"], ["--out"]),
    (["dtar", "--out", "a.gif"], ["no Poincare section"]),
    (["dsac", "--set", "nosuch=1", "--out", "a.gif"], ["nosuch"]),
])
def test_bad_input_is_one_line(tmp_path, monkeypatch, capsys, args, words):
    from climb.cli import main
    monkeypatch.chdir(tmp_path)
    try:
        rc = main(["animate", *args])
    except SystemExit as exc:          # argparse's usage errors
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in lines[0], lines[0]
    assert not list(tmp_path.iterdir())          # nothing written


def test_a_plan_file_that_is_not_json_is_one_line(tmp_path):
    bad = tmp_path / "plan.json"
    bad.write_text("{not json")
    with pytest.raises(ModelError, match="not a JSON plan file"):
        A.animate("parkourbot", plan=str(bad), out=str(tmp_path / "a.gif"))


def test_a_drawing_point_needs_every_phase_it_uses(tmp_path):
    text = (ROOT / "modelgen" / "specs" / "parkourbot.toml").read_text()
    bad = text.replace('left_foot = { stance = "foot", flight = ["x - zeta0_hat*l0*cos(psi0)", '
                       '"y - zeta0_hat*l0*sin(psi0)"] }', 'left_foot = "foot"')
    assert bad != text
    f = tmp_path / "pk.toml"
    f.write_text(bad)
    with pytest.raises(SpecError) as err:
        load_spec(f)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("pk.toml: drawing.points.left_foot: ")
    assert "x_foot" in msg and "'flight'" in msg


def test_a_drawing_that_the_flip_does_not_mirror_is_refused(tmp_path):
    from climb.modelgen.emit import render_model
    text = (ROOT / "modelgen" / "specs" / "parkourbot.toml").read_text()
    bad = text.replace('right_foot = ["x + zeta0_hat*l0*cos(psi0)"', 'right_foot = ["x + l0*cos(psi0)"')
    assert bad != text
    f = tmp_path / "pk.toml"
    f.write_text(bad)
    with pytest.raises(SpecError, match=r"drawing\.points\.\w+: under flip 'mirror' in phase 'flight'"):
        render_model(load_spec(f))


def test_main_job_pictures(tmp_path):
    paths = A.main_job_pictures(tmp_path)
    assert [Path(p).name for p in paths] == ["dsac.gif", "dsac_snapshots.png"]
    with Image.open(paths[0]) as im:
        assert im.n_frames == A.frame_count(20, 3.0)      # 4 leaps of 0.314 s < 3 s: 3 s at 20 fps
    with Image.open(paths[1]) as im:
        assert im.size[0] > 3 * im.size[1]
