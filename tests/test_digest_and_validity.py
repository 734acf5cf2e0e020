"""The machine-independent digest, and the checks every generator's result passes before it
enters the world (built-in or third-party)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from buildingsketch.engine.mesh import Mesh
from buildingsketch.engine.plugin_api import BlockType, Generated, Registry
from buildingsketch.engine.validity import checked_generated, mesh_problem, plain_data
from buildingsketch.engine.plugin_api import PluginError
from conftest import ToyRecognizer, box_mesh, square, toy_generate, toy_template


def _build(registry, entries=2):
    from buildingsketch.engine.config import Config
    from buildingsketch.engine.io.sketch import run_entries
    from buildingsketch.engine.world import Engine

    eng = Engine(Config(), registry=registry, recognizer=ToyRecognizer())
    run_entries(eng, [{"strokes": [square(cx=0.3 * i, half=0.05 + 0.01 * i)], "appearance": None}
                      for i in range(entries)])
    return eng


def _toy(gen):
    return Registry([BlockType("toybox", "mass", toy_template, gen, provider="tests", version="1")])


def test_digest_ignores_last_bit_noise_but_digest_exact_does_not():
    eng = _build(_toy(toy_generate))
    try:
        d, x = eng.digest(), eng.digest_exact()
        e, p = eng.blocks()[0]
        p.mesh.vertices = np.nextafter(p.mesh.vertices, np.float32(np.inf))  # what another CPU may give
        p.footprint = p.footprint + 1e-9
        assert eng.digest() == d
        assert eng.digest_exact() != x
    finally:
        eng.close()


@pytest.mark.parametrize("change", ["move 2 mm", "triangles", "material", "type"])
def test_digest_sees_what_a_user_would_call_a_different_result(change):
    eng = _build(_toy(toy_generate))
    try:
        d = eng.digest()
        e, p = eng.blocks()[1]
        if change == "move 2 mm":
            p.footprint = p.footprint + np.array([0.002, 0.0])
        elif change == "triangles":
            p.mesh = Mesh.concat([p.mesh, box_mesh(2, 3, 0, 1, 2, 3)])
        elif change == "material":
            p.mesh.materials[0] = 2
        else:
            p.block_type = "other"
        assert eng.digest() != d
    finally:
        eng.close()


def _gen_returning(mutate):
    def gen(ctx):
        g = toy_generate(ctx)
        return mutate(g)
    return gen


def _flip(g):
    g.mesh = Mesh(g.mesh.vertices, g.mesh.faces[:, ::-1], g.mesh.materials)
    return g


def _open(g):
    g.mesh = Mesh(g.mesh.vertices, g.mesh.faces[:-1], g.mesh.materials[:-1])
    return g


def _bad_index(g):
    f = g.mesh.faces.copy()
    f[0, 0] = 99
    g.mesh = Mesh(g.mesh.vertices, f, g.mesh.materials)
    return g


def _bad_material(g):
    m = g.mesh.materials.copy()
    m[3] = 200
    g.mesh = Mesh(g.mesh.vertices, g.mesh.faces, m)
    return g


def _object_params(g):
    g.params = {"fn": object()}
    return g


@pytest.mark.parametrize("mutate,words", [
    (_flip, "inside out"), (_open, "not a closed"), (_bad_index, "out of range"),
    (_bad_material, "unknown material"), (_object_params, "not plain data"),
    (lambda g: "junk", "not Generated"),
])
def test_invalid_results_are_plugin_errors_not_blocks(mutate, words):
    eng = _build(_toy(_gen_returning(mutate)), entries=1)
    try:
        assert eng.blocks() == []
        (r,) = eng.session.rejected
        assert r.kind == "plugin_error" and words in r.reason and "toybox" in r.reason, r.reason
        assert eng.session.plugin_errors
    finally:
        eng.close()


def test_generator_bug_is_a_plugin_error_with_traceback_logged(caplog):
    def buggy(ctx):
        return None.attribute  # noqa: B018 - the bug under test

    eng = _build(_toy(buggy), entries=1)
    try:
        (r,) = eng.session.rejected
        assert r.kind == "plugin_error" and "AttributeError" in r.reason
        assert any(rec.exc_info for rec in caplog.records), "traceback should be in the log"
    finally:
        eng.close()


def test_numpy_params_become_plain_data_and_everything_saves(tmp_path):
    """A plug-in returning numpy scalars in params used to break digest, report and scene save."""
    from buildingsketch.engine.cli import write_outputs

    def np_params(ctx):
        g = toy_generate(ctx)
        g.params = {"w": np.float32(0.5), "n": np.int64(3), "ok": np.bool_(True), "v": np.arange(3.0)}
        return g

    eng = _build(_toy(np_params), entries=1)
    try:
        (e, p), = eng.blocks()
        assert p.params == {"w": 0.5, "n": 3, "ok": True, "v": [0.0, 1.0, 2.0]}
        assert type(p.params["w"]) is float and type(p.params["n"]) is int
        eng.digest()
        write_outputs(eng, str(tmp_path), render=False)
        rep = json.loads((tmp_path / "report.json").read_text())
        assert rep["blocks"][0]["entry"] == 1 and rep["digest"] and rep["digest_exact"]
    finally:
        eng.close()


def test_plain_data_refuses_nonfinite_and_deep():
    with pytest.raises(ValueError):
        plain_data({"x": float("nan")})
    deep: list = []
    for _ in range(50):
        deep = [deep]
    with pytest.raises(ValueError):
        plain_data(deep)


def test_valid_box_passes_and_footprint_is_checked():
    m = box_mesh(0, 1, 0, 1, 0, 1)
    assert mesh_problem(m) is None
    g = Generated({}, m, np.zeros((2, 2)), 0.0, 1.0)
    with pytest.raises(PluginError):
        checked_generated("x", g)
