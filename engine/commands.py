"""User actions as command objects, so every action can be undone and redone.

A command changes components through the engine (inside its world context) and knows how to
reverse itself. Systems push commands; the `undo`/`redo` panel presses walk the stack. Flags
(`Stroke.state`, `Primitive.alive`) are flipped rather than entities deleted, which keeps undo
cheap and esper's query caches warm.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import esper

from buildingsketch.components import Appearance, Hierarchy, Primitive, Stroke, Transform


class Command:
    name = "command"

    def do(self, engine) -> None:
        raise NotImplementedError

    def undo(self, engine) -> None:
        raise NotImplementedError


@dataclass
class AddStroke(Command):
    stroke: int
    name: str = "add stroke"

    def do(self, engine):
        st = esper.component_for_entity(self.stroke, Stroke)
        st.state = "done"
        if self.stroke not in engine.session.pending_strokes:
            engine.session.pending_strokes.append(self.stroke)

    def undo(self, engine):
        esper.component_for_entity(self.stroke, Stroke).state = "deleted"
        if self.stroke in engine.session.pending_strokes:
            engine.session.pending_strokes.remove(self.stroke)
        engine.events.emit("stroke_deleted", self.stroke)


@dataclass
class DeleteStrokes(Command):
    """Cancel (the last stroke) or a scribble (the strokes it covers)."""

    strokes: list[int]
    name: str = "delete strokes"
    _pending_pos: dict[int, int] = field(default_factory=dict)

    def do(self, engine):
        pend = engine.session.pending_strokes
        self._pending_pos = {s: pend.index(s) for s in self.strokes if s in pend}
        for s in self.strokes:
            esper.component_for_entity(s, Stroke).state = "deleted"
            if s in pend:
                pend.remove(s)
            engine.events.emit("stroke_deleted", s)

    def undo(self, engine):
        pend = engine.session.pending_strokes
        for s in self.strokes:
            esper.component_for_entity(s, Stroke).state = "done"
        for s, pos in sorted(self._pending_pos.items(), key=lambda kv: kv[1]):
            pend.insert(pos, s)


def consume_strokes(engine, strokes) -> None:
    """Strokes made into something (a block, openings): no longer pending."""
    for s in strokes:
        esper.component_for_entity(s, Stroke).state = "consumed"
        if s in engine.session.pending_strokes:
            engine.session.pending_strokes.remove(s)


def return_strokes(engine, strokes) -> None:
    """What they made undone: the strokes are pending again, first, for the next Generate."""
    for s in strokes:
        esper.component_for_entity(s, Stroke).state = "done"
    engine.session.pending_strokes[:0] = [s for s in strokes if s not in engine.session.pending_strokes]


@dataclass
class GenerateBlock(Command):
    """The block already exists (created by the generation system); do/undo show and hide it."""

    block: int
    strokes: tuple[int, ...]
    name: str = "generate block"
    absorbed: tuple[int, ...] = ()  # roofs merged into this one: hidden while it exists

    def do(self, engine):
        for e in self.absorbed:
            q = esper.component_for_entity(e, Primitive)
            q.alive, q.dirty = False, True
            engine.session.dirty_blocks.append(e)
        p = esper.component_for_entity(self.block, Primitive)
        p.alive, p.dirty = True, True
        consume_strokes(engine, self.strokes)
        engine.session.dirty_blocks.append(self.block)

    def undo(self, engine):
        p = esper.component_for_entity(self.block, Primitive)
        p.alive, p.dirty = False, True
        return_strokes(engine, self.strokes)
        engine.session.dirty_blocks.append(self.block)
        engine.events.emit("block_deleted", self.block)
        for e in self.absorbed:
            q = esper.component_for_entity(e, Primitive)
            q.alive, q.dirty = True, True
            engine.session.dirty_blocks.append(e)


def subtree(block: int) -> list[int]:
    """The block and everything resting on or attached to it, parents first."""
    out, todo = [], [block]
    while todo:
        e = todo.pop(0)
        if e in out:  # a cycle would be a bug elsewhere; never loop on it
            continue
        out.append(e)
        todo.extend(esper.component_for_entity(e, Hierarchy).children)
    return out


@dataclass
class DeleteBlock(Command):
    """Deletes the block and what rests on or is attached to it (a roof without its mass, stairs
    without their facade make no sense); undo restores them all."""

    block: int
    name: str = "delete block"
    _blocks: list[int] = field(default_factory=list)

    def do(self, engine):
        if not self._blocks:
            self._blocks = [e for e in subtree(self.block) if esper.component_for_entity(e, Primitive).alive]
        for e in self._blocks:
            p = esper.component_for_entity(e, Primitive)
            p.alive, p.dirty = False, True
            engine.session.dirty_blocks.append(e)
            engine.events.emit("block_deleted", e)

    def undo(self, engine):
        for e in self._blocks:
            p = esper.component_for_entity(e, Primitive)
            p.alive, p.dirty = True, True
            engine.session.dirty_blocks.append(e)


Pose = tuple[tuple[float, float, float], float]


@dataclass
class MoveBlocks(Command):
    """One move or rotate gesture (or scripted action): every block of the moved subtree, with
    its pose before and after (support and snapping included)."""

    before: dict[int, Pose]
    after: dict[int, Pose]
    name: str = "move block"

    def _apply(self, engine, poses):
        for e, pose in poses.items():
            tr = esper.component_for_entity(e, Transform)
            tr.translation, tr.yaw = tuple(float(c) for c in pose[0]), float(pose[1])
            esper.component_for_entity(e, Primitive).dirty = True
            engine.session.dirty_blocks.append(e)
            engine.events.emit("block_moved", e)

    def do(self, engine):
        self._apply(engine, self.after)

    def undo(self, engine):
        self._apply(engine, self.before)


@dataclass
class SetAppearance(Command):
    before: Appearance
    after: Appearance
    name: str = "set appearance"

    def do(self, engine):
        engine.session.appearance = Appearance(**self.after.as_dict())

    def undo(self, engine):
        engine.session.appearance = Appearance(**self.before.as_dict())


@dataclass
class RestyleBlock(Command):
    """A block regenerated with another appearance (Apply): swaps the generated geometry and
    parameters (and its openings' records, when it has openings); the pose and the hierarchy
    stay."""

    block: int
    before: dict
    after: dict
    name: str = "apply appearance"

    def _apply(self, engine, state):
        from buildingsketch.components import Openings

        p = esper.component_for_entity(self.block, Primitive)
        for k, v in state.items():
            if k == "openings":  # cut again into the new walls (systems/openings.py recut)
                esper.component_for_entity(self.block, Openings).items = list(v)
            else:
                setattr(p, k, v)
        p.dirty = True
        engine.session.dirty_blocks.append(self.block)

    def do(self, engine):
        self._apply(engine, self.after)

    def undo(self, engine):
        self._apply(engine, self.before)


@dataclass
class CutOpenings(Command):
    """Openings cut into blocks' walls by one Generate (or one cut_openings call): for each block
    its mesh and opening list before and after; the loops drawn for them are consumed (undo
    gives them back, pending, as it does for a block)."""

    changes: dict  # block -> {"before": (mesh, [Opening]), "after": (mesh, [Opening])}
    strokes: tuple[int, ...] = ()
    name: str = "cut openings"

    def _apply(self, engine, which: str) -> None:
        from buildingsketch.components import Openings

        for e, ch in self.changes.items():
            mesh, items = ch[which]
            p = esper.component_for_entity(e, Primitive)
            p.mesh, p.dirty = mesh, True
            esper.component_for_entity(e, Openings).items = list(items)
            engine.session.dirty_blocks.append(e)

    def do(self, engine):
        self._apply(engine, "after")
        consume_strokes(engine, self.strokes)

    def undo(self, engine):
        self._apply(engine, "before")
        return_strokes(engine, self.strokes)


class CommandStack:
    def __init__(self, engine, limit: int = 1000):
        self.engine = engine
        self.done: list[Command] = []
        self.undone: list[Command] = []
        self.limit = limit

    def push(self, cmd: Command) -> None:
        """Do a command (the caller is inside the engine's world context)."""
        cmd.do(self.engine)
        self.done.append(cmd)
        del self.done[:-self.limit]
        self.undone.clear()

    def undo(self) -> Command | None:
        if not self.done:
            self.engine.session.say("nothing to undo")
            return None
        cmd = self.done.pop()
        cmd.undo(self.engine)
        self.undone.append(cmd)
        self.engine.session.say(f"undid {cmd.name}")
        return cmd

    def redo(self) -> Command | None:
        if not self.undone:
            self.engine.session.say("nothing to redo")
            return None
        cmd = self.undone.pop()
        cmd.do(self.engine)
        self.done.append(cmd)
        self.engine.session.say(f"redid {cmd.name}")
        return cmd
