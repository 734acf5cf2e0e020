"""Desktop input: pixel -> 3D by plane, extruded surface and ray cast onto blocks; the adapter's
keys, events and strokes through the engine."""
from __future__ import annotations

import numpy as np
import pytest

from buildingsketch.engine.input.desktop import DesktopInput
from buildingsketch.engine.input.projection import (Camera, ExtrudedSurface, Plane, fit_plane, look_at,
                                                    orthographic, pixel_ray, project_pixel, ray_triangles)
from buildingsketch.engine.input.synth import SessionScript
from conftest import box_mesh, square


@pytest.fixture
def cam():
    return Camera.looking_at((0.2, 0.9, 0.9), (0.0, 0.3, 0.0), width=1000, height=700, fovy=50)


def test_pixel_ray_goes_through_the_point_it_shows(cam):
    p = np.array([0.07, 0.31, -0.05])
    o, d = pixel_ray(cam, *cam.to_pixel(p))
    v = p - o
    assert np.linalg.norm(np.cross(v, d)) < 1e-9 * max(1, np.linalg.norm(v))
    assert np.linalg.norm(d) == pytest.approx(1.0)


def test_projection_onto_horizontal_and_vertical_planes(cam):
    for p, plane in (([0.05, 0.3, -0.02], Plane.horizontal(0.3)),
                     ([0.1, 0.45, 0.0], Plane.vertical((0, 0, 0), (0, 0, 1))),
                     ([-0.1, 0.2, 0.05], Plane((0, 0.2, 0), (0.1, 1, 0.2)))):
        p = np.asarray(p, dtype=float)
        p = p - ((p - plane.point) @ plane.normal) * plane.normal  # on the plane
        hit = project_pixel(cam, *cam.to_pixel(p), plane)
        assert hit == pytest.approx(p, abs=1e-9)
    # looking away from a plane behind the camera: no hit
    assert project_pixel(cam, 500, 350, Plane.horizontal(5.0)) is None


def test_projection_with_an_orthographic_camera():
    cam = Camera(look_at((0, 2, 0.001), (0, 0, 0)), orthographic(0.5, 1.0), 800, 800)
    p = np.array([0.1, 0.3, -0.2])
    assert project_pixel(cam, *cam.to_pixel(p), Plane.horizontal(0.3)) == pytest.approx(p, abs=1e-9)


def test_projection_onto_an_extruded_surface(cam):
    u = np.linspace(0, np.pi, 25)
    profile = np.stack([0.15 * np.cos(u), np.zeros_like(u), -0.15 * np.sin(u)], axis=1)  # arc behind origin
    surf = ExtrudedSurface(profile, (0, 0.5, 0))
    # a point on the surface: halfway up, between two profile vertices
    a, b = profile[12], profile[13]
    p = 0.5 * (a + b) + [0, 0.25, 0]
    hit = project_pixel(cam, *cam.to_pixel(p), surf)
    assert hit == pytest.approx(p, abs=1e-9)
    assert surf.describe()["mode"] == "extruded"


def test_ray_cast_onto_a_block_mesh(cam):
    # mesh vertices are float32: micrometre tolerance
    mesh = box_mesh(-0.05, 0.05, 0.0, 0.3, -0.05, 0.05)
    top = np.array([0.01, 0.3, 0.02])
    assert project_pixel(cam, *cam.to_pixel(top), [mesh]) == pytest.approx(top, abs=1e-6)
    front = np.array([0.0, 0.15, 0.05])  # the +z facade faces the camera
    assert project_pixel(cam, *cam.to_pixel(front), [mesh]) == pytest.approx(front, abs=1e-6)
    # nearest of two meshes wins; a miss is None
    far = box_mesh(-0.05, 0.05, 0.0, 0.3, -0.4, -0.3)
    assert project_pixel(cam, *cam.to_pixel(top), [far, mesh]) == pytest.approx(top, abs=1e-6)
    assert project_pixel(cam, 0, 0, [mesh]) is None
    assert ray_triangles((0, 0, 0), (1, 0, 0), np.zeros((0, 3, 3))) is None


def test_fit_plane():
    pts = square()
    pl = fit_plane(pts)
    assert pl.normal == pytest.approx([0, 1, 0]) and pl.point[1] == pytest.approx(0.3)


def _drag(desk, t0, pixels, button="left"):
    frames, t = [], t0
    seq = [{"type": "down", "x": pixels[0][0], "y": pixels[0][1], "button": button}]
    seq += [{"type": "move", "x": x, "y": y} for x, y in pixels[1:]]
    for i, ev in enumerate(seq):
        t += 1 / 90
        frames.append(desk.frame(t, [ev]))
    t += 1 / 90
    frames.append(desk.frame(t, [{"type": "up", "x": pixels[-1][0], "y": pixels[-1][1], "button": button}]))
    for _ in range(2):
        t += 1 / 90
        frames.append(desk.frame(t))
    return frames, t


def test_mouse_strokes_land_on_the_drawing_plane(make_engine, cam):
    eng = make_engine()
    desk = DesktopInput(cam, engine=eng, height=0.3)
    seen = []
    eng.events.subscribe("drawing_plane_changed", seen.append)
    loop = square(y=0.3, half=0.05, n=40)
    frames, t = _drag(desk, 0.0, [cam.to_pixel(p) for p in loop])
    for f in frames:
        eng.step(f)
    (_, st), = eng.strokes(states=("done",))
    assert np.allclose(st.raw[:, 1], 0.3, atol=1e-6)
    assert st.closed
    # keys: raise the plane 2 cm, then draw again: the stroke is 2 cm higher
    t += 1 / 90
    eng.step(desk.frame(t, keys=["]", "]"]))
    assert [d["point"][1] for d in seen] == pytest.approx([0.31, 0.32])
    line = [cam.to_pixel(p) for p in np.linspace([-0.1, 0.32, 0.1], [0.1, 0.32, 0.1], 20)]
    frames, t = _drag(desk, t, line)
    for f in frames:
        eng.step(f)
    st2 = eng.strokes(states=("done",))[-1][1]
    assert np.allclose(st2.raw[:, 1], 0.32, atol=1e-6)
    # Return is Generate
    t += 1 / 90
    eng.step(desk.frame(t, keys=["Return"]))
    eng.finish()
    assert len(eng.blocks()) == 1


def test_vertical_plane_and_extruded_surface_keys(make_engine, cam):
    eng = make_engine()
    desk = DesktopInput(cam, engine=eng)
    seen = []
    eng.events.subscribe("drawing_plane_changed", seen.append)
    eng.step(desk.frame(0.01, keys=["e"]))  # no profile yet
    assert any("profile" in m for m in eng.session.messages) and seen == []
    eng.step(desk.frame(0.02, mouse=[{"type": "move", "x": 500, "y": 350}], keys=["v"]))
    assert seen[-1]["kind"] == "vertical"
    # draw a profile on the ground plane, then extrude it
    eng.step(desk.frame(0.03, keys=["h"]))
    u = np.linspace(0, np.pi, 20)
    arc = np.stack([0.15 * np.cos(u), np.full_like(u, 0.3), -0.15 * np.sin(u)], axis=1)
    frames, t = _drag(desk, 0.03, [cam.to_pixel(p) for p in arc])
    for f in frames:
        eng.step(f)
    t += 1 / 90
    eng.step(desk.frame(t, keys=["e"]))
    assert seen[-1]["mode"] == "extruded" and desk.mode == "extruded"
    p = 0.5 * (desk.surface.profile[9] + desk.surface.profile[10]) + [0, 0.1, 0]
    assert desk.project(*cam.to_pixel(p)) == pytest.approx(p, abs=1e-6)


def test_geometry_mode_draws_on_a_block_and_falls_back_to_the_plane(make_engine, cam):
    eng = make_engine()
    eng.run(SessionScript().generate([square(half=0.05)]).frames)
    (_, blk), = eng.blocks()
    desk = DesktopInput(cam, engine=eng, height=0.0)
    eng.step(desk.frame(eng.session.frame.t + 0.01, keys=["g"]))
    # a line across the +z facade (z = 0.05), from y 0.1 to 0.2
    pts = np.linspace([-0.03, 0.1, 0.05], [0.03, 0.2, 0.05], 20)
    frames, t = _drag(desk, eng.session.frame.t, [cam.to_pixel(p) for p in pts])
    for f in frames:
        eng.step(f)
    st = eng.strokes(states=("done",))[-1][1]
    assert np.allclose(st.raw[:, 2], 0.05, atol=1e-5)
    # off the block, the ray lands on the drawing plane (ground)
    assert desk.project(*cam.to_pixel([0.3, 0.0, 0.3]))[1] == pytest.approx(0.0, abs=1e-9)


def test_right_button_does_not_draw(make_engine, cam):
    eng = make_engine()
    desk = DesktopInput(cam, engine=eng)
    frames, _ = _drag(desk, 0.0, [cam.to_pixel(p) for p in square()], button="right")
    for f in frames:
        eng.step(f)
    assert eng.strokes() == []
