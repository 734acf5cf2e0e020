"""The renderer's screen-space ambient occlusion (engine/render/renderer.py): the inner corner
where a block's wall meets the ground gets darker with AO, while open ground, the middle of a
flat wall and the sky stay as they are without it; the picture is the same every frame.
Skipped with the reason when no EGL context can be created on this machine."""
from __future__ import annotations

import numpy as np
import pytest

from buildingsketch.engine.input.projection import Camera, look_at, perspective
from buildingsketch.engine.palette import BACKGROUND_RGB
from buildingsketch.engine.render import renderer as offscreen

from conftest import box_mesh

_ok, _why = offscreen.egl_available()
pytestmark = pytest.mark.skipif(not _ok, reason=f"no headless GL: {_why}")

SIZE = (320, 200)


def _frame(r) -> np.ndarray:
    r.draw(None)
    return np.asarray(r.read_image().convert("RGB")).astype(float)


def _at(img: np.ndarray, cam: Camera, point) -> np.ndarray:
    """The mean colour of the 3x3 pixels around where `point` is seen."""
    x, y = cam.to_pixel(point)
    x, y = int(round(x)), int(round(y))
    assert 1 <= x < SIZE[0] - 1 and 1 <= y < SIZE[1] - 1, f"{point} is off the picture"
    return img[y - 1:y + 2, x - 1:x + 2].reshape(-1, 3).mean(axis=0)


def _cameras():
    eye, target = (0.3, 0.25, 0.5), (0.0, 0.05, 0.0)
    yield "centred", Camera.looking_at(eye, target, width=SIZE[0], height=SIZE[1])
    # a VR eye's projection is off-centre: the AO pass rebuilds positions through it
    proj = perspective(50.0, SIZE[0] / SIZE[1])
    proj[0, 2], proj[1, 2] = 0.15, -0.1
    yield "off-centre", Camera(look_at(eye, target), proj, SIZE[0], SIZE[1])


@pytest.mark.parametrize("samples", [0, 4])
@pytest.mark.parametrize("which", ["centred", "off-centre"])
def test_ao_darkens_the_wall_ground_corner_only(samples, which):
    # a 10 cm brick block on the ground, seen from in front of its +z face (the app's camera view)
    cam = dict(_cameras())[which]
    r = offscreen.Renderer(SIZE, samples=samples, ao=False)
    r.camera, r.default_view = cam, "camera"
    try:
        r.update_block(1, box_mesh(-0.05, 0.05, 0.0, 0.2, -0.05, 0.05), True)
        off = _frame(r)
        r.ao = True  # the switch alone redraws (the kept scene layer is not reused)
        on = _frame(r)
    finally:
        r.release()

    ground_corner = (0.0, 0.0, 0.056)  # on the ground, 6 mm in front of the wall
    wall_corner = (0.0, 0.006, 0.05)   # on the wall, 6 mm above the ground
    for p in (ground_corner, wall_corner):
        assert _at(on, cam, p).mean() < _at(off, cam, p).mean() - 6, f"no AO at {p}"
    # the points are what they say: brick red on the wall, grey ground in front of it
    wall = _at(off, cam, wall_corner)
    assert wall[0] > wall[2] + 30
    g = _at(off, cam, ground_corner)
    assert abs(g[0] - g[2]) < 25

    # open ground well beyond the AO radius and the middle of the flat wall: no self-occlusion
    for p in ((-0.3, 0.0, 0.2), (0.25, 0.0, -0.1), (0.0, 0.12, 0.05)):
        assert np.abs(_at(on, cam, p) - _at(off, cam, p)).max() <= 2.0, f"AO changed {p}"
    # the sky: untouched, no halo
    sky = np.round(np.array(BACKGROUND_RGB) * 255)
    assert np.abs(on[:4] - sky).max() <= 2 and np.abs(on[:4] - off[:4]).max() <= 1
    # AO only ever darkens
    assert (on.mean(axis=2) <= off.mean(axis=2) + 2).all()


def test_ao_is_deterministic():
    """A fixed kernel and noise texture: the same picture from frame to frame and renderer to
    renderer (nothing random per frame)."""
    imgs = []
    for _ in range(2):
        r = offscreen.Renderer(SIZE, samples=0)
        assert r.ao  # on by default
        r.scene_cache = False  # draw every frame, do not copy the kept layer
        try:
            r.update_block(1, box_mesh(-0.05, 0.05, 0.0, 0.2, -0.05, 0.05), True)
            r.update_block(2, box_mesh(0.06, 0.12, 0.0, 0.08, -0.04, 0.04), True)
            imgs += [_frame(r), _frame(r)]
        finally:
            r.release()
    for img in imgs[1:]:
        assert np.array_equal(img, imgs[0])
    r = offscreen.Renderer(SIZE, samples=0, ao=False)
    try:
        r.update_block(1, box_mesh(-0.05, 0.05, 0.0, 0.2, -0.05, 0.05), True)
        r.update_block(2, box_mesh(0.06, 0.12, 0.0, 0.08, -0.04, 0.04), True)
        plain = _frame(r)
    finally:
        r.release()
    # ... and it does something in the default 3/4 view (the headless PNGs): the gap between the
    # two blocks and their feet are darker
    assert (imgs[0].mean(axis=2) < plain.mean(axis=2) - 5).sum() > 50


def test_ao_in_the_plan_view_leaves_flat_ground_alone():
    """The plan view is orthographic (the AO pass's other projection): open ground and the roof
    stay as they are, the ground right beside a low block darkens."""
    imgs = {}
    for ao in (False, True):
        r = offscreen.Renderer(SIZE, samples=0, ao=ao)
        try:
            r.update_block(1, box_mesh(-0.05, 0.05, 0.0, 0.02, -0.05, 0.05), True)  # 2 m high at 1:100
            r.draw(None, view="top")
            imgs[ao] = np.asarray(r.read_image().convert("RGB")).astype(float).mean(axis=2)
            to_px = lambda x, z: tuple(int(round(v)) for v in (
                (r._proj @ r._view @ np.array([x, 0.0, z, 1.0]))[:2] * [0.5, -0.5] + 0.5) * SIZE)
        finally:
            r.release()
    off, on = imgs[False], imgs[True]
    for x, z in ((0.0, 0.0), (0.115, 0.06), (-0.115, -0.06)):  # the roof's middle, open ground
        px, py = to_px(x, z)
        assert abs(on[py, px] - off[py, px]) <= 2.0, (x, z)
    px, py = to_px(0.053, 0.0)  # the ground 3 mm from the +x wall
    assert on[py - 1:py + 2, px - 1:px + 2].mean() < off[py - 1:py + 2, px - 1:px + 2].mean() - 6


def test_ao_while_moving_off_draws_moving_frames_without_ao_and_adds_it_when_still():
    """`ao_while_moving = False` (the desktop app on a software renderer): a frame whose view
    changed is the picture without AO; the first frame that sees the same view again has AO and
    is kept, so later idle frames copy it."""
    cams = dict(_cameras())
    cam, other = cams["centred"], Camera.looking_at((0.35, 0.3, 0.45), (0.0, 0.05, 0.0), width=SIZE[0], height=SIZE[1])
    r = offscreen.Renderer(SIZE, samples=0, ao=False)
    r.camera, r.default_view = cam, "camera"
    try:
        r.update_block(1, box_mesh(-0.05, 0.05, 0.0, 0.2, -0.05, 0.05), True)
        off = _frame(r)
        r.ao, r.ao_while_moving = True, False
        r.camera = other
        _frame(r)  # moving: another view
        r.camera = cam
        moved = _frame(r)  # the view changed again: still no AO
        assert not r.ao_drawn and np.abs(moved - off).max() <= 1
        still = _frame(r)  # the same view twice running: AO, and the layer is kept
        assert r.ao_drawn and not r.scene_cached
        kept = _frame(r)
        assert r.scene_cached and r.ao_drawn and np.array_equal(kept, still)
        p = (0.0, 0.0, 0.056)  # the ground in front of the wall
        assert _at(still, cam, p).mean() < _at(off, cam, p).mean() - 6
        r.ao_while_moving = True  # always: the first frame of a new view has AO
        r.camera = other
        _frame(r)
        assert r.ao_drawn
    finally:
        r.release()
    assert offscreen.is_software(offscreen.get_context()) == ("llvmpipe" in offscreen.egl_available()[1].lower())
