# SPDX-License-Identifier: GPL-3.0-or-later
"""The two exceptions the bridge raises, and the translation of the engine's errors into them."""

from .. import engine


class BridgeError(Exception):
    """Bad input or a failed step; the message is one sentence for the user."""


class Cancelled(Exception):
    """The user cancelled a long operation; nothing was changed."""


def _engine_error(e):
    if isinstance(e, engine.EngineError) and e.status == "cancelled":
        return Cancelled()
    message = str(e)
    if message and not message.endswith("."):
        message += "."
    return BridgeError(message[:1].upper() + message[1:])
