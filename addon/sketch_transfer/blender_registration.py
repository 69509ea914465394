# SPDX-License-Identifier: GPL-3.0-or-later
"""Registers the Blender half of the add-on: property groups, operators, panels and handlers.

``sketch_transfer.register()`` (``__init__.py``) calls :func:`register`; ``classes`` lists every
class in registration order (property groups before the groups and panels that use them).
"""

import bpy

from . import bridge, io_operators, operators, overlay, properties, ui, versioning

classes = properties.classes + operators.classes + io_operators.classes + ui.classes


def register():
    properties.add_option_properties()  # from the core's option schema, before the group registers
    for cls in classes:
        bpy.utils.register_class(cls)
    properties.register_properties()
    bridge.register_handlers()
    operators.register_handlers()
    overlay.register()
    io_operators.register_menus()
    versioning.register()


def unregister():
    versioning.unregister()
    io_operators.unregister_menus()
    overlay.unregister()
    operators.unregister_handlers()
    bridge.unregister_handlers()
    bridge.forget()
    properties.unregister_properties()
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
