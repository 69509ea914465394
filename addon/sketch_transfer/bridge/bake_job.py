# SPDX-License-Identifier: GPL-3.0-or-later
"""The bake job: bind if needed, compute every output frame, then write them in one go.

Nothing is written until a whole bake has been computed: a failure or a cancel leaves the file as
it was.
"""

import bpy

from .. import engine, targets
from .bake_state import record_inputs
from .bake_write import BAKE_RECORD, check_bake_mode, resolve_cache_path, write_bake
from .binding import _bind_steps, _source_frame, cached, prepare_bind
from .errors import Cancelled, _engine_error
from .frames import FrameRestore, frame_range, output_plan
from .inputs import _check_target, settings_of
from .meshdata import _depsgraph, transform_flat
from .preview import preview_stop


class BakeJob:
    """Binds (if needed), evaluates every output frame, then writes the bake.

    Drive it with :meth:`steps` (a generator of (fraction, text)) from a modal operator, or call
    :meth:`run`. :meth:`cancel` stops it before anything is written.
    """

    def __init__(self, scene, mode=None, cache_path=None, threaded=False):
        self.scene = scene
        settings = settings_of(scene)
        self.uid = settings.uid  # the target it bakes, whichever the panel shows meanwhile
        self.mode = mode or settings.bake_mode
        self.cache_path = cache_path
        self.threaded = threaded
        self.cancelled = False
        self.summary = None
        self._bind_job = None

    def cancel(self):
        self.cancelled = True
        if self._bind_job is not None:
            self._bind_job.cancelled = True

    def _check_cancel(self):
        if self.cancelled:
            raise Cancelled()

    def run(self):
        for _ in self.steps():
            pass
        return self.summary

    def steps(self):
        with targets.pinned(self.scene, self.uid):
            yield from self._steps()

    def _steps(self):
        # No reference to the target's settings is kept across a yield: adding a target meanwhile
        # may move the settings of the others in memory.
        scene, settings = self.scene, settings_of(self.scene)
        target = _check_target(settings)
        check_bake_mode(target, self.mode)
        if self.mode == "CACHE":
            self.cache_path = resolve_cache_path(scene, target, self.cache_path)
        start, end = frame_range(scene)
        keys, outputs, spacing = output_plan(start, end, settings.key_step, settings.inbetweens)
        preview_stop(scene)
        with FrameRestore(scene):
            yield 0.0, "Reading the inputs"
            inputs = prepare_bind(scene)
            bound = cached(scene)
            recomputed = False
            if bound is None or bound.signature != inputs.signature:
                recomputed = True
                bound = yield from _bind_steps(scene, inputs, self.threaded, self, 0.3, previous=bound)
            self._check_cancel()
            objects = [bpy.data.objects[name] for name in bound.source_names]
            key_results = []
            moved = [False] * len(objects)  # per source: did it move over the key frames?
            first_sources = None
            for i, frame in enumerate(keys):
                yield 0.3 + 0.5 * i / len(keys), "Key frame %d (%d of %d)" % (frame, i + 1, len(keys))
                self._check_cancel()
                scene.frame_set(frame)
                sources = _source_frame(bound, _depsgraph(), objects, frame)
                if first_sources is None:
                    first_sources = sources
                else:
                    moved = [m or a != b for m, a, b in zip(moved, first_sources, sources)]
                try:
                    key_results.append(bound.binding.frame(sources))
                except engine.EngineError as e:
                    raise _engine_error(e, bound.binding.pair_names) from None
            inverse = bound.target_matrix.inverted()
            results = []
            for j, (time_, what) in enumerate(outputs):
                if j % 8 == 0:
                    yield 0.8 + 0.15 * j / len(outputs), "Frame %g (%d of %d)" % (time_, j + 1, len(outputs))
                    self._check_cancel()
                if isinstance(what, int):
                    world = key_results[what]
                else:
                    a, b, t = what
                    try:
                        world = bound.binding.inbetween(key_results[a], key_results[b], t)
                    except engine.EngineError as e:
                        raise _engine_error(e, bound.binding.pair_names) from None
                results.append(transform_flat(world, inverse, "f"))
            self._check_cancel()
        yield 0.95, "Writing the bake"
        self._check_cancel()
        times = [t for t, _ in outputs]
        # The last step: no yield after writing, so a cancel can never come after the bake is written.
        write_bake(target, self.mode, times, results, spacing, self.cache_path)
        rec = target[BAKE_RECORD]
        rec["inputs"] = record_inputs(scene, bound)  # for the panel's stale-bake line (bake_state.py)
        warnings = []
        if len(keys) > 1:
            for name, m in zip(bound.source_names, moved):
                if not m:
                    warnings.append("The source '%s' does not move from frame %d to %d: its pairs bake the same "
                                    "pose on every frame. Animate it, or check the frame range."
                                    % (name, keys[0], keys[-1]))
        self.summary = {"frames": len(results), "keys": len(keys), "mode": self.mode,
                        "rebound": recomputed, "times": times, "warnings": warnings}
