# SPDX-License-Identifier: GPL-3.0-or-later
"""Where the tests find the shared data, and what a missing prerequisite means (no other imports, so
that the Blender tests use the same rules: blender_tests/support.py imports this module).

The real meshes, contours and videos are not part of the repository (their terms are in the shared
folder's DATA.md). A test that needs them looks in, in order:

1. ``$SKETCH_TRANSFER_DATA``, if set (then only there),
2. else ``$SAT_SHARED_DATA`` (the older name, still honoured), if set,
3. else ``../shared/data`` beside the repository.

When it is absent the test is skipped with one line naming the folders looked in and the variable
that points at another one. Under ``CI=true`` (as ``.ci/run`` runs) the same line is a **failure**:
CI must not go green on a skip. The same holds when the compiled core does not load.
"""

import os
import unittest

ENV = "SKETCH_TRANSFER_DATA"
OLD_ENV = "SAT_SHARED_DATA"
REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", ".."))
MARKER = "horse-gallop"  # a folder every copy of the shared data has


def ci():
    """True under CI=true (also 1 / yes), where a missing prerequisite fails instead of skipping."""
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def candidates():
    """The folders looked in, as (how it was chosen, path): the first variable that is set, alone
    (a folder named explicitly is not silently replaced by another), else ../shared/data."""
    for name in (ENV, OLD_ENV):
        if os.environ.get(name):
            return [(f"${name}", os.path.abspath(os.environ[name]))]
    return [("beside the repository", os.path.normpath(os.path.join(REPO, "..", "shared", "data")))]


def folder():
    """The shared data folder, or None."""
    for _, path in candidates():
        if os.path.isdir(os.path.join(path, MARKER)):
            return path
    return None


def unavailable(reason):
    """Skips the calling test (or class) with `reason`; under CI=true fails it instead."""
    if ci():
        raise AssertionError(f"CI=true, so this is a failure, not a skip: {reason}")
    raise unittest.SkipTest(reason)


def data_missing_reason(path=None):
    if path is not None:
        return (f"shared data incomplete: {path} is absent (set {ENV}=/path/to/shared/data to use "
                "another copy)")
    looked = ", ".join(p for _, p in candidates())
    return f"shared data not found in {looked} (set {ENV}=/path/to/shared/data to point at it)"


def require_data(*parts):
    """The shared data folder (or the path of `parts` inside it), or a skip/failure naming it."""
    root = folder()
    if root is None:
        unavailable(data_missing_reason())
    path = os.path.join(root, *parts)
    if parts and not os.path.exists(path):
        unavailable(data_missing_reason(path))
    return path


def job_path(path, base):
    """A path of a committed job file (relative to its folder `base`), made absolute; one into
    ../shared/data beside the repository is moved into the folder actually found, and must exist
    there (a glob pattern: its folder must)."""
    full = os.path.normpath(os.path.join(base, path))
    default = os.path.normpath(os.path.join(REPO, "..", "shared", "data"))
    if not full.startswith(default + os.sep):
        return full
    root = require_data()
    moved = os.path.join(root, os.path.relpath(full, default))
    probe = os.path.dirname(moved) if any(c in os.path.basename(moved) for c in "*?[") else moved
    if not os.path.exists(probe):
        unavailable(data_missing_reason(probe))
    return moved
