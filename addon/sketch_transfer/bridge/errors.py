# SPDX-License-Identifier: GPL-3.0-or-later
"""The two exceptions the bridge raises, and the translation of the engine's errors into them."""

import re

from .. import engine


class BridgeError(Exception):
    """Bad input or a failed step; the message is one sentence for the user."""


class Cancelled(Exception):
    """The user cancelled a long operation; nothing was changed."""


# The core's and the engine's words -> the panel's labels (the user never sees a job file here).
_PANEL_WORDS = (
    ("increase source_radius", "increase the pair's Source Radius (turn off Automatic)"),
    ("increase target_radius", "increase the pair's Target Radius (turn off Automatic)"),
    ("source_radius", "Source Radius"),
    ("target_radius", "Target Radius"),
    ("use mode 'as-is'", "use the placement As Drawn"),
    ("ROI", "region"),
    ("sketches", "strokes"),
    ("sketch", "stroke"),
)
# "pair 4: ...", "pair 4, source sketch: ..." (the core counts pairs from 0) and "pairs[4].weight"
# (the engine's field paths).
_PAIR_INDEX = re.compile(r"\bpairs?(?: (\d+)\b|\[(\d+)\]\.?)")


def panel_message(message, pair_names=()):
    """A core or engine message in the panel's words: pairs by name, options by their labels."""
    def pair(m):
        k = int(m.group(1) if m.group(1) is not None else m.group(2))
        if k >= len(pair_names):
            return m.group(0)
        return "pair '%s'%s" % (pair_names[k], " " if m.group(2) is not None and m.group(0).endswith(".") else "")
    message = _PAIR_INDEX.sub(pair, message)
    for word, label in _PANEL_WORDS:
        message = message.replace(word, label)
    return message


def _engine_error(e, pair_names=()):
    if isinstance(e, engine.EngineError) and e.status == "cancelled":
        return Cancelled()
    message = panel_message(str(e), pair_names)
    if message and not message.endswith("."):
        message += "."
    return BridgeError(message[:1].upper() + message[1:])
