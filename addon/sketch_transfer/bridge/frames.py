# SPDX-License-Identifier: GPL-3.0-or-later
"""Which frames a bake produces (key frames and in-betweens), and putting the scene back on its frame."""

import bisect
import math

from .errors import BridgeError
from .inputs import settings_of


class FrameRestore:
    """Context manager that puts the scene back on its frame."""

    def __init__(self, scene, always=False):
        self.scene = scene
        self.frame = scene.frame_current
        self.subframe = scene.frame_subframe
        self.always = always

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.always or (self.scene.frame_current, self.scene.frame_subframe) != (self.frame, self.subframe):
            self.scene.frame_set(self.frame, subframe=self.subframe)
        return False


def frame_range(scene):
    settings = settings_of(scene)
    if settings.use_scene_range:
        return scene.frame_start, scene.frame_end
    return settings.frame_start, settings.frame_end


def output_plan(start, end, step, inbetweens):
    """Key frames and output times.

    Key frames: start, start + step, ... and ``end`` itself. Output times: a uniform grid from
    ``start`` with spacing step / (inbetweens + 1), up to ``end``. Each output time is either a key
    frame or an in-between at parameter t between its two neighbouring key frames.
    Returns (keys, outputs) with outputs a list of (time, key_index) or (time, (a, b, t)).
    """
    if end < start:
        raise BridgeError("The frame range ends (%d) before it starts (%d)." % (end, start))
    keys = list(range(start, end + 1, step))
    if keys[-1] != end:
        keys.append(end)
    spacing = step / (inbetweens + 1)
    count = int(math.floor((end - start) / spacing + 1e-9)) + 1
    outputs = []
    for j in range(count):
        time_ = start + j * spacing
        g = bisect.bisect_right(keys, time_ + 1e-9) - 1
        if abs(time_ - keys[g]) < 1e-9:
            outputs.append((float(keys[g]), g))
        else:
            a, b = keys[g], keys[g + 1]
            outputs.append((time_, (g, g + 1, (time_ - a) / (b - a))))
    return keys, outputs, spacing
