"""The command line: one-line errors with exit status 2, and the subcommands of interfaces.md."""
from __future__ import annotations

import subprocess
import sys

import pytest


def bs(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "buildingsketch", *args], capture_output=True, text=True, cwd=cwd)


@pytest.mark.parametrize("name, content, needle", [
    ("a.jsonl", '{"t": 0.0, "hands": []}\nnot json\n', "a.jsonl:2: not JSON"),
    ("b.jsonl", '{"t": 0.1, "hands": []}\n{"t": 0.05, "hands": []}\n', "does not increase"),
    ("c.jsonl", '{"t": 0.1, "hands": [], "press": "explode"}\n', "press 'explode'"),
    ("d.jsonl", '{"t": 0.1, "hands": [{"side": "right", "thumb_tip": [1, 2]}]}\n', "thumb_tip"),
    ("e.jsonl", '', "no frames"),
    ("f.bsrec", 'hello', "not a buildingsketch recording"),
])
def test_replay_bad_input_one_line_exit_2(tmp_path, name, content, needle):
    p = tmp_path / name
    p.write_text(content)
    r = bs("replay", str(p), "--out", str(tmp_path / "out"))
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert str(p) in r.stderr


@pytest.mark.parametrize("doc, needle", [
    ("{", "not JSON"),
    ('{"blocks": 3}', "'blocks' list"),
    ('{"blocks": [{"strokes": []}]}', "blocks[0] needs a non-empty 'strokes' list"),
    ('{"blocks": [{"strokes": [[[0, 1]]]}]}', "blocks[0].strokes[0] is not a list of [x, y, z] points"),
    ('{"blocks": [{"strokes": [[[0, 1, NaN]]]}]}', "NaN"),
])
def test_sketch_bad_input(tmp_path, doc, needle):
    p = tmp_path / "s.json"
    p.write_text(doc)
    r = bs("sketch", str(p), "--out", str(tmp_path / "out"))
    assert r.returncode == 2
    assert needle in r.stderr and "Traceback" not in r.stderr


def test_missing_file(tmp_path):
    r = bs("replay", str(tmp_path / "nope.bsrec"), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "nope.bsrec" in r.stderr


def test_help_and_version():
    assert bs("--version").stdout.startswith("buildingsketch ")
    r = bs("--help")
    for cmd in ("demo", "replay", "sketch", "plugins", "bench", "desktop", "vr", "train"):
        assert cmd in r.stdout


def test_first_run_notice_says_why_it_is_slow(monkeypatch, capsys):
    from buildingsketch.engine import cli
    from buildingsketch.engine.recognition import Recognizer, runtime
    from buildingsketch.engine.recognition.data import builtin_registry

    assert runtime.kernels_cached() in (True, False, None)
    calls = []
    monkeypatch.setattr(runtime, "before_compile", lambda: calls.append(1))
    monkeypatch.setattr(runtime, "kernels_cached", lambda: False)
    Recognizer(builtin_registry())
    assert calls == [1]  # the first Recognizer on a machine says it is compiling
    monkeypatch.setattr(runtime, "kernels_cached", lambda: True)
    Recognizer(builtin_registry())
    assert calls == [1]
    cli._first_run_notice()
    assert "compiling the recognizer's kernels" in capsys.readouterr().err
