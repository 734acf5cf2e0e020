"""The sun's shadow map during a drag (engine/render/renderer.py: Renderer.shadow_split): while
the same few blocks change frame after frame, the map of all the others is kept and each frame
only adds the moving ones. The pictures must be those of a full redraw (up to depth ties where
two blocks touch), the moved block's shadow must follow it, and any other change must rebuild
the kept map. Skipped with the reason when no EGL context can be created on this machine."""
from __future__ import annotations

import numpy as np
import pytest

from buildingsketch.engine.input.projection import Camera
from buildingsketch.engine.render import renderer as offscreen

from conftest import box_mesh

_ok, _why = offscreen.egl_available()
pytestmark = pytest.mark.skipif(not _ok, reason=f"no headless GL: {_why}")

SIZE = (320, 200)


def _frames(split: bool, steps, draws: int = 1):
    """Pictures (and whether the kept map was used) of a 40-block street while `steps` runs:
    each step is a list of (block, x, z, height) updates before one frame."""
    r = offscreen.Renderer(SIZE, samples=0, ao=False)
    r.shadow_split = split
    r.camera = Camera.looking_at((0.5, 0.4, 0.6), (0.0, 0.05, 0.0), width=SIZE[0], height=SIZE[1])
    r.default_view = "camera"
    out = []
    try:
        for i in range(40):
            x, z = (i % 8) * 0.08 - 0.3, (i // 8) * 0.08 - 0.2
            r.update_block(i + 1, box_mesh(x, x + 0.04, 0.0, 0.05 + 0.01 * (i % 3), z, z + 0.04), True)
        r.draw(None)
        for updates in steps:
            for e, x, z, h in updates:
                r.update_block(e, box_mesh(x, x + 0.04, 0.0, h, z, z + 0.04), True)
            for _ in range(draws):  # a VR frame draws twice (two eyes)
                r.draw(None)
            out.append((np.asarray(r.read_image().convert("RGB")).astype(int), r.shadow_split_used))
    finally:
        r.release()
    return out


def test_a_dragged_block_adds_its_shadow_to_the_kept_map_of_the_others():
    drag = [[(7, -0.3 + 0.03 * k, 0.01, 0.15)] for k in range(6)]
    # frame 4: another block changes too (a neighbour snapped, say): the kept map is redrawn
    drag.insert(4, [(7, -0.18, 0.01, 0.15), (12, 0.02, -0.12, 0.12)])
    drag.insert(5, [(7, -0.17, 0.01, 0.15)])
    split, full = _frames(True, drag), _frames(False, drag)
    assert [u for _, u in split] == [False, True, True, True, False, False, True, True]
    assert not any(u for _, u in full)
    for (a, _), (b, _) in zip(split, full):
        differ = (np.abs(a - b).max(axis=2) > 10).mean()
        assert differ < 5e-4, f"{differ:.4%} of the picture differs from a full redraw"
    # the moved block's shadow follows it: the pictures of its first and last place differ
    # beyond the block itself
    assert (np.abs(split[0][0] - split[-1][0]).max(axis=2) > 10).mean() > 0.002


def test_many_blocks_changing_at_once_redraw_the_whole_map():
    # a quarter or more of the blocks at once (undo of a big move, a load): no kept map
    steps = [[(e, ((e - 1) % 8) * 0.08 - 0.3 + 0.01 * k, ((e - 1) // 8) * 0.08 - 0.2, 0.08) for e in range(1, 12)]
             for k in range(3)]
    assert not any(u for _, u in _frames(True, steps))


def test_two_draws_per_frame_keep_the_split():
    # a VR frame draws each eye: the second draw sees no change and must not end the drag
    drag = [[(7, -0.3 + 0.03 * k, 0.01, 0.15)] for k in range(5)]
    two, one = _frames(True, drag, draws=2), _frames(False, drag)
    assert [u for _, u in two] == [False, True, True, True, True]
    for (a, _), (b, _) in zip(two, one):
        assert (np.abs(a - b).max(axis=2) > 10).mean() < 5e-4
