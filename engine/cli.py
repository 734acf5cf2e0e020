"""The `buildingsketch` command line (interfaces.md).

Bad input gives one line naming the file and what is wrong, exit status 2, no traceback.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from importlib import resources

EXIT_BAD_INPUT = 2
EXIT_FAILED = 1  # the run itself went wrong: a generator bug, fewer blocks than recorded, another digest


class CLIError(Exception):
    """A one-line user-facing error (exit status 2)."""


def _user_errors():
    from buildingsketch.engine.input.handframes import InputFileError
    from buildingsketch.engine.io.recording import RecordingError
    from buildingsketch.engine.io.scene import SceneError

    return (InputFileError, RecordingError, SceneError, CLIError)


def demo_session_path() -> str:
    return str(resources.files("buildingsketch.assets") / "sessions" / "demo.bsrec")


def write_outputs(engine, out: str, render: bool, report: dict | None = None) -> list[str]:
    """report.json always (`report` if given, which gets the renders and missing outputs
    added); model.glb / model.obj / renders where those subsystems exist. Returns the list of
    things that could not be produced (never faked)."""
    from buildingsketch.engine.io.report import build_report, write_report

    from buildingsketch.engine.io.scene import save_scene

    os.makedirs(out, exist_ok=True)
    missing = []
    report = build_report(engine) if report is None else report
    save_scene(engine, os.path.join(out, "scene.bsscene"))  # the whole world, to reopen later
    try:
        from buildingsketch.engine.io import export
    except ImportError:
        missing.append("model.glb/model.obj (export is not implemented yet)")
    else:
        try:
            export.write_glb(engine, os.path.join(out, "model.glb"))
            export.write_obj(engine, os.path.join(out, "model.obj"))
        except Exception as e:
            missing.append(f"model export failed: {type(e).__name__}: {e}")
    if render:
        try:
            from buildingsketch.engine.render import renderer as offscreen
        except ImportError:
            missing.append("render.png (the renderer is not implemented yet)")
        else:
            try:
                report["renders"] = offscreen.render_pngs(engine, out)
            except Exception as e:
                missing.append(f"render failed: {type(e).__name__}: {e}")
    report["missing_outputs"] = missing
    write_report(report, os.path.join(out, "report.json"))
    return missing


def _summary(engine, out: str, report: dict, extra: list[str] = ()) -> None:
    """The run in a few lines, from the report.json just written."""
    blocks = engine.blocks()
    print(f"{len(blocks)} block(s), {len(engine.session.rejected)} rejected, "
          f"{engine.session.frame_index + 1} frames; outputs in {out}/")
    for e, p in blocks:
        print(f"  #{e} {p.block_type:<9} conf {p.confidence:.2f}  {p.mesh.triangle_count:>6} tris  "
              f"recognize {p.timings_ms.get('recognition', 0):.2f} ms  generate {p.timings_ms.get('generation', 0):.1f} ms")
    tot = report["totals"]
    floors = ", ".join(f"{t['floors']}" for t in tot["per_tree"] if t["masses"])
    print(f"  massing: {tot['trees']} building(s), floors {floors or '-'}, gross floor area "
          f"{tot['gross_floor_area_m2']:,.0f} m² (model scale 1:{engine.config.model_scale:g})")
    for r in engine.session.rejected:
        print(f"  rejected Generate #{r.entry}: {r.reason}")
    for w in extra:
        print(f"  warning: {w}")
    for m in report["missing_outputs"]:
        print(f"  missing: {m}")
    print(f"  digest {report['digest']}")


def _failed(res, expect_digest: bool = False) -> int:
    """Exit status of a finished run: 1, with one line on stderr, when it did not do its job.
    The outputs are written either way (nothing is lost), but a demo that builds nothing is a
    failure, not a success with a summary."""
    problems = res.failures(expect_digest)
    if not problems:
        return 0
    print(f"buildingsketch: error: {'; '.join(problems)}", file=sys.stderr)
    return EXIT_FAILED


def cmd_replay(args, expect_digest: bool = False) -> int:
    from buildingsketch.engine.io.report import build_report
    from buildingsketch.engine.io.sketch import replay

    res = replay(args.file)
    try:
        report = build_report(res.engine)
        write_outputs(res.engine, args.out, args.render, report)
        warnings = list(res.warnings)
        if not expect_digest and res.recorded_digest and res.recorded_digest != report["digest"]:
            warnings.append(f"digest differs from the one recorded ({res.recorded_digest[:16]}...)")
        _summary(res.engine, args.out, report, warnings)
        return _failed(res, expect_digest)
    finally:
        res.engine.close()


def cmd_demo(args) -> int:
    path = demo_session_path()
    if not os.path.exists(path):
        raise CLIError(f"{path}: bundled demo session is missing (run scripts/record_demo_desktop.py)")
    args.file, args.render = path, True
    print(f"replaying bundled session {os.path.basename(path)} headless")
    return cmd_replay(args, expect_digest=True)  # the bundled demo must match on any machine


def cmd_sketch(args) -> int:
    from buildingsketch.engine.io.report import build_report
    from buildingsketch.engine.io.sketch import sketch

    res = sketch(args.file)
    try:
        report = build_report(res.engine)
        write_outputs(res.engine, args.out, args.render, report)
        _summary(res.engine, args.out, report)
        return _failed(res)
    finally:
        res.engine.close()


def cmd_export(args) -> int:
    """model.glb, model.obj + model.mtl and/or model.ifc (docs/outputs.md) of a saved scene, or
    of a recording replayed headless; nothing else is written."""
    from buildingsketch.engine.io import export

    formats = list(dict.fromkeys(args.format or ("glb", "obj")))
    if "ifc" in formats:  # the optional extra: say so before replaying or writing anything
        from buildingsketch.engine.io import ifc

        try:
            ifc.require_ifcopenshell()
        except ifc.IfcUnavailable as e:
            raise CLIError(str(e)) from None

    src, res = args.file, None
    if src.endswith(".bsscene"):
        from buildingsketch.engine.io.scene import load_scene

        engine = load_scene(src)
    elif src.endswith((".bsrec", ".jsonl")):
        from buildingsketch.engine.io.sketch import replay

        res = replay(src)
        engine = res.engine
    else:
        raise CLIError(f"{src}: not a scene (.bsscene) or a recording (.bsrec, .jsonl)")
    try:
        written = []
        try:
            os.makedirs(args.out, exist_ok=True)
            for fmt in formats:
                if fmt == "glb":
                    export.write_glb(engine, os.path.join(args.out, "model.glb"))
                    written.append("model.glb")
                elif fmt == "ifc":
                    ifc.write_ifc(engine, os.path.join(args.out, "model.ifc"))
                    written.append("model.ifc")
                else:
                    export.write_obj(engine, os.path.join(args.out, "model.obj"))
                    written += ["model.obj", "model.mtl"]
        except OSError as e:
            raise CLIError(f"{args.out}: cannot write ({e.strerror})") from None
        print(f"{len(engine.blocks())} block(s) exported to {args.out}/: {', '.join(written)}")
        for w in (res.warnings if res is not None else ()):
            print(f"  warning: {w}")
        return _failed(res) if res is not None else 0
    finally:
        engine.close()


def _facade_engine(src: str):
    """(engine, block id as that input's report.json names it -> entity) of a scene or a
    replayed recording. A loaded scene keeps its saved ids (engine/io/scene.py) unless an id is
    out of reach; the map covers both."""
    if src.endswith(".bsscene"):
        import msgpack

        from buildingsketch.engine.io.scene import load_scene

        engine = load_scene(src)  # validates the file; its saved block ids are then trusted
        with open(src, "rb") as f:
            saved = [int(b["id"]) for b in msgpack.unpackb(f.read(), raw=False, strict_map_key=False)["blocks"]]
        return engine, dict(zip(saved, engine.session.blocks))
    if src.endswith((".bsrec", ".jsonl")):
        from buildingsketch.engine.io.sketch import replay

        res = replay(src)
        return res.engine, {e: e for e in res.engine.session.blocks}
    raise CLIError(f"{src}: not a scene (.bsscene) or a recording (.bsrec, .jsonl)")


def cmd_facade(args) -> int:
    """Cut the openings drawn in a facade sketch image into one facade of a block
    (docs/facade-images.md). Everything is checked before anything is written; the outputs are
    staged beside DIR and moved in, so a failed run leaves DIR as it was."""
    import shutil
    import tempfile

    from buildingsketch.engine.geometry import facade_image

    try:
        shapes = facade_image.detect_shapes(args.image)
    except facade_image.FacadeImageError as e:
        raise CLIError(str(e) if args.image in str(e) else f"{args.image}: {e}") from None
    if args.detect_only:
        rows = ",\n".join(f"  {json.dumps(x)}" for x in shapes)  # one shape a line
        print(f'{{"image": {json.dumps(args.image)}, "shapes": [\n{rows}\n]}}')
        return 0
    if not shapes:
        raise CLIError(f"{args.image}: no closed shapes found in the sketch (nothing to cut)")
    found = shapes  # as detected, in the sketch's own coordinates
    missing = [f for f, v in (("--scene", args.scene), ("--block", args.block), ("--face", args.face), ("--out", args.out)) if v is None]
    if missing:
        raise CLIError(f"facade: {', '.join(missing)} needed to cut the shapes (or --detect-only to list them)")
    try:
        from buildingsketch.engine.actions import cut_openings
    except ImportError:
        raise CLIError("facade: this build cannot cut openings yet (buildingsketch.engine.actions.cut_openings is missing)") from None
    from buildingsketch.components import Primitive
    from buildingsketch.engine.io.report import build_report

    engine, ids = _facade_engine(args.scene)
    try:
        alive = {n: e for n, e in ids.items() if e in dict(engine.blocks())}
        if args.block not in alive:
            raise CLIError(f"{args.scene}: no block {args.block} (blocks: {', '.join(map(str, sorted(alive))) or 'none'})")
        entity = alive[args.block]
        faces = len(engine.component(entity, Primitive).footprint)
        if not 0 <= args.face < faces:
            raise CLIError(f"{args.scene}: block {args.block} has faces 0..{faces - 1}, not {args.face}")
        floors = None
        if args.floors:  # the sketch shows only these floors
            lo, _, hi = args.floors.partition("-")
            try:
                floors = (int(lo), int(hi or lo))
            except ValueError:
                raise CLIError(f"facade: --floors {args.floors!r} is not FIRST-LAST (e.g. 1-2)") from None
        try:
            face, edges, shapes = facade_image.place_on_block(engine, entity, args.face, shapes, floors=floors,
                                                              whole_facade=args.whole_facade)
        except facade_image.FacadeImageError as e:
            raise CLIError(f"facade: block {args.block}: {e}") from None
        before = engine.digest()
        refused = list(cut_openings(engine, entity, face, shapes, source="image"))
        engine.finish()
        if len(refused) >= len(shapes) or engine.digest() == before:
            more = f" (and {len(refused) - 1} more refused)" if len(refused) > 1 else ""
            raise CLIError(f"{args.image}: no shape could be cut into block {args.block} face {args.face}: "
                           f"{refused[0] if refused else 'the block did not change'}{more}")
        report = build_report(engine)
        report["facade_image"] = {"image": os.path.abspath(args.image), "block": args.block, "face": face,
                                  "edges": edges, "shapes": found, "refused": refused}
        try:
            os.makedirs(args.out, exist_ok=True)
            stage = tempfile.mkdtemp(prefix=".facade-", dir=args.out)
        except OSError as e:
            raise CLIError(f"{args.out}: cannot write ({e.strerror})") from None
        try:
            lost = write_outputs(engine, stage, args.render, report)
            import cv2

            cv2.imwrite(os.path.join(stage, "facade_detected.png"), facade_image.annotate(args.image, found))
            for name in sorted(os.listdir(stage)):
                os.replace(os.path.join(stage, name), os.path.join(args.out, name))
        except OSError as e:
            raise CLIError(f"{args.out}: cannot write ({e.strerror})") from None
        finally:
            shutil.rmtree(stage, ignore_errors=True)
        kinds = [s["kind"] for s in shapes]
        where = f"face {face}" if len(edges) == 1 else f"the facade of edges {edges[0]}-{edges[-1]}"
        print(f"{len(shapes) - len(refused)} of {len(shapes)} opening(s) from {args.image} "
              f"({kinds.count('window')} window(s), {kinds.count('door')} door(s)) cut into block {args.block} "
              f"{where}; outputs in {args.out}/ (the block is #{entity} there)")
        for r in refused:
            print(f"  refused: {r}")
        for m in lost:
            print(f"  missing: {m}")
        return 0
    finally:
        engine.close()


def cmd_plugins(args) -> int:
    from buildingsketch.engine.plugin_api import default_registry

    reg = default_registry()
    rows = [{"name": t.name, "category": t.category, "provider": t.provider, "version": t.version,
             "fits_onto": list(t.fits_onto), "description": t.description} for t in reg]
    if args.json:
        print(json.dumps({"plugins": rows, "errors": [{"plugin": e.plugin, "error": e.message} for e in reg.errors]},
                         indent=1))
        return 0
    print(f"{'name':<12} {'category':<8} {'provider':<24} version")
    for r in rows:
        print(f"{r['name']:<12} {r['category']:<8} {r['provider']:<24} {r['version']}")
    for e in reg.errors:
        print(f"broken plug-in {e.plugin}: {e.message}")
    return 0


def cmd_bench(args) -> int:
    from buildingsketch.engine.bench import harness as bench

    return bench.main(json_out=args.json, quick=args.quick, only=args.only)


def cmd_train(args) -> int:
    try:
        from buildingsketch.engine.recognition import train
    except ImportError as e:
        raise CLIError(f"training needs the 'train' extra (pip install 'buildingsketch[train]'): {e}") from None
    return int(train.run(args) or 0)


def cmd_view(args) -> int:
    from buildingsketch.engine.apps import viewer

    try:
        out, n = viewer.write_view(args.path, args.out)
    except viewer.ViewerError as e:
        raise CLIError(str(e)) from None
    print(f"wrote {out} ({n} block(s) listed); open it in a browser, no server needed")
    return 0


def cmd_app(args) -> int:
    import importlib

    name = args.command
    app = importlib.import_module(f"buildingsketch.engine.apps.{name}")
    return int(getattr(app, f"run_{name}")(args) or 0)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="buildingsketch", description="Freehand mid-air sketching of buildings.")
    ap.add_argument("--version", action="store_true", help="print the version and exit")
    sub = ap.add_subparsers(dest="command")
    p = sub.add_parser("demo", help="replay the bundled example session headless")
    p.add_argument("--out", default="out")
    p.set_defaults(fn=cmd_demo)
    p = sub.add_parser("replay", help="replay a .bsrec recording or .jsonl hand-frame file")
    p.add_argument("file")
    p.add_argument("--out", required=True)
    p.add_argument("--render", action="store_true")
    p.set_defaults(fn=cmd_replay)
    p = sub.add_parser("sketch", help="build a model from a strokes .json file, one Generate per entry")
    p.add_argument("file")
    p.add_argument("--out", required=True)
    p.add_argument("--render", action="store_true")
    p.set_defaults(fn=cmd_sketch)
    p = sub.add_parser("export", help="write model.glb / model.obj / model.ifc of a .bsscene, or of a replayed .bsrec / .jsonl")
    p.add_argument("file", metavar="SCENE_OR_RECORDING")
    p.add_argument("--format", action="append", choices=("glb", "obj", "ifc"),
                   help="glb, obj (writes model.mtl too) or ifc (IFC 4, needs the 'ifc' extra); repeat for "
                        "several; default glb and obj")
    p.add_argument("--out", required=True)
    p.set_defaults(fn=cmd_export)
    p = sub.add_parser("facade", help="cut the openings drawn in a facade sketch image into one facade of a block")
    p.add_argument("image", metavar="IMAGE", help="a photo or scan of the sketch (PNG, JPEG, ...)")
    p.add_argument("--scene", metavar="SCENE_OR_RECORDING", help="a .bsscene, or a .bsrec / .jsonl replayed first")
    p.add_argument("--block", type=int, metavar="N", help="the block's id, as the scene's report.json names it")
    p.add_argument("--face", type=int, metavar="K", help="footprint edge K (from corner K to K+1), from 0")
    p.add_argument("--out", metavar="DIR", help="where the cut scene and its outputs go")
    p.add_argument("--whole-facade", action="store_true",
                   help="the sketch spans the whole facade through edge K (edges meeting at under 25 degrees, e.g. a curved wall)")
    p.add_argument("--floors", metavar="FIRST-LAST", help="the sketch shows only these floors (from 1), e.g. 1-2 of a tower")
    p.add_argument("--render", action="store_true")
    p.add_argument("--detect-only", action="store_true", help="print the shapes found (JSON) and stop")
    p.set_defaults(fn=cmd_facade)
    p = sub.add_parser("view", help="write a self-contained HTML page showing a model.glb (three.js) and its block list")
    p.add_argument("path", metavar="DIR_OR_GLB", help="an output directory with model.glb (and report.json), or a .glb")
    p.add_argument("--out", metavar="FILE.html", help="default: DIR/view.html, or the .glb's name with .html")
    p.set_defaults(fn=cmd_view)
    p = sub.add_parser("plugins", help="list registered block types")
    p.add_argument("--json", action="store_true")
    p.set_defaults(fn=cmd_plugins)
    p = sub.add_parser("bench", help="run the benchmark suite")
    p.add_argument("--json", action="store_true")
    p.add_argument("--quick", action="store_true", help="fewer repetitions")
    p.add_argument("--only", action="append", help="run only these groups (engine, input, recognition, generation)")
    p.set_defaults(fn=cmd_bench)
    p = sub.add_parser("train", help="train the recognizer and segmenter (needs the 'train' extra)")
    try:
        from buildingsketch.engine.recognition import train as _train

        _train.add_arguments(p)
    except Exception:  # torch missing: the subcommand still exists and says what to install
        pass
    p.set_defaults(fn=cmd_train)
    for name, helptext in (("desktop", "interactive desktop app (mouse)"), ("vr", "VR app (OpenVR + Leap Motion)")):
        p = sub.add_parser(name, help=helptext)
        p.add_argument("--record", help="record the session to this .bsrec file")
        p.add_argument("--open", help="start from a saved scene (.bsscene, e.g. from replay --out)")
        p.add_argument("--save", help="save the scene here when the app closes (.bsscene)")
        p.set_defaults(fn=cmd_app)
    return ap


def _first_run_notice() -> None:
    """Say why the first recognition on a machine is slow: numba compiles the recognizer's
    kernels once (then they load from its cache in a fraction of a second)."""
    print("buildingsketch: first run here: compiling the recognizer's kernels (about half a minute, once)",
          file=sys.stderr, flush=True)


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.version:
        from buildingsketch import __version__

        print(f"buildingsketch {__version__}")
        return 0
    if not getattr(args, "fn", None):
        ap.print_help()
        return 0
    if args.fn in (cmd_replay, cmd_demo, cmd_sketch, cmd_export, cmd_facade, cmd_app, cmd_bench):
        from buildingsketch.engine.recognition import runtime

        runtime.before_compile = _first_run_notice  # the commands that may recognize
    try:
        return args.fn(args)
    except _user_errors() as e:
        print(f"buildingsketch: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # output piped into `head` and closed: not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
