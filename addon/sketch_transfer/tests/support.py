# SPDX-License-Identifier: GPL-3.0-or-later
"""Shared helpers of the tests: data location, small meshes, running the CLI in-process."""

import contextlib
import io
import json
import math
import os
import unittest

from sketch_transfer import cli, engine, objio

from . import prerequisites

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, "..", "..", ".."))
PACKAGE_PARENT = os.path.dirname(os.path.dirname(os.path.abspath(engine.__file__)))  # for PYTHONPATH


def shared_data():
    """The shared test data folder, or None (where it is looked for: prerequisites.py)."""
    return prerequisites.folder()


def skip_without_data(*parts):
    """The shared data folder (or `parts` inside it); absent: a skip naming the folder, a failure
    under CI=true."""
    return prerequisites.require_data(*parts)


def skip_without_core():
    """The compiled module; when it does not load: a skip saying why, a failure under CI=true."""
    if not engine.core_available():
        try:
            engine._core()
        except engine.CoreUnavailableError as e:
            prerequisites.unavailable(f"compiled core not available: {e}")
    return engine._core()


def run_cli(*argv):
    """Runs the CLI in this process; returns (exit code, stdout text, stderr text)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main([str(a) for a in argv])
        except SystemExit as e:  # argparse usage errors
            code = e.code
    return code, out.getvalue(), err.getvalue()


def write_json(path, obj):
    with open(path, "w") as f:
        json.dump(obj, f, indent=1)


def octahedron(scale=1.0, offset=(0.0, 0.0, 0.0)):
    """A closed, outward-oriented octahedron: (positions, triangles) as lists."""
    v = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]
    v = [tuple(scale * c + o for c, o in zip(p, offset)) for p in v]
    f = [(0, 2, 4), (2, 1, 4), (1, 3, 4), (3, 0, 4), (2, 0, 5), (1, 2, 5), (3, 1, 5), (0, 3, 5)]
    return v, f


def write_simple_obj(path, vertices, faces=()):
    with open(path, "w") as f:
        for p in vertices:
            f.write("v %r %r %r\n" % tuple(float(c) for c in p))
        for face in faces:
            f.write("f " + " ".join(str(i + 1) for i in face) + "\n")


def frames_of(folder, count, pattern="frame_{:04d}.obj"):
    return [objio.read_obj(os.path.join(folder, pattern.format(i))) for i in range(count)]


def max_distance(a, b):
    """Largest |a_i - b_i| over the vertices of two flat xyz arrays."""
    return math.sqrt(max((a[i] - b[i]) ** 2 + (a[i + 1] - b[i + 1]) ** 2 + (a[i + 2] - b[i + 2]) ** 2
                         for i in range(0, len(a), 3)))


def diagonal(positions):
    lo = [min(positions[c::3]) for c in range(3)]
    hi = [max(positions[c::3]) for c in range(3)]
    return math.dist(lo, hi)
