# SPDX-License-Identifier: GPL-3.0-or-later
"""Sketch Transfer: reuse existing animation on a new character by drawing stroke pairs.

The package has two halves:

* a bpy-free half — ``engine`` (the only importer of the compiled ``_sat`` module), ``jobfile``,
  ``objio``, ``cli`` — that runs in any Python >= 3.10 (``python3 -m sketch_transfer run JOB``);
* a Blender half — the ``bridge`` package (the one layer that turns Blender data into the engine's
  inputs and writes the results back; its ``__init__`` lists its modules, one per concern),
  ``blender_versions`` (the adapter: everything that differs between Blender 3.4 and 5.x),
  ``properties``, ``operators``, ``ui`` — registered by :func:`register` when Blender loads the add-on.

Only the Blender half touches Blender data, and not only ``bridge``: ``bridge`` reads the meshes
and strokes at bind time and writes the results (shape keys, caches, preview, exports);
``blender_versions`` creates and reads grease-pencil and annotation strokes and keys F-curves;
``operators`` and ``api`` add and remove pairs, keys and strokes; ``properties`` holds the settings
stored in the .blend file; ``ui`` draws them. Importing the package never imports ``bpy``.
"""

bl_info = {
    "name": "Sketch Transfer",
    "author": "Sketch Transfer developers",
    "version": (0, 1, 0),
    # 3.4 and newer: Debian's builds and the official ones (Python 3.10 in 3.4-4.0, 3.11 in 4.1-5.0,
    # 3.13 from 5.1; the compiled core is built for the CPython 3.10 limited API). Linux x86-64 only.
    "blender": (3, 4, 0),
    "location": "View3D > Sidebar > Sketch Transfer",
    "description": "Transfer animation from several sources to one target along drawn stroke pairs",
    "category": "Animation",
}

__version__ = "0.1.0"


def register():
    from . import blender_registration

    blender_registration.register()


def unregister():
    from . import blender_registration

    blender_registration.unregister()
