# SPDX-License-Identifier: GPL-3.0-or-later
"""Job files, formats "sketch-transfer-job/2" and "/1": parse, validate strictly, load the meshes they name.

A job is a JSON object naming a target (a mesh, or a point cloud: an OBJ without faces), source
animations (3D OBJ frames, or 2D contours, masks or SVG frames that become bipyramid control meshes,
SPEC §7), sketch pairs and options; docs/job-format.md is its reference. Validation stops at the
first problem with one line that names the field path, e.g.

    pairs[2].target_sketch.mode: expected one of 'as-is', 'surface', 'inside', got 'inner'

Sources of different lengths share one output timeline: source frame i sits at timeline frame
offset + i * step and is held until the next one; before its start a source holds frame 0 (its rest
pose), after its end its last frame, unless it loops (see Source.frame_at).

Paths in a job are relative to the job file's folder (absolute input paths are allowed). Output
names (the optional "outputs" object) must stay inside the output folder: no absolute paths, no
'..'. parse_job never imports the compiled core: a job with 3D sources can be checked without it
(2D sources need it in load_meshes, where the contours are put into correspondence).
"""

import glob
import json
import math
import os
import time
import string
from array import array

from . import engine, limits, objio, pngread, sources2d

__all__ = ["FORMAT", "JobError", "Job", "Source", "SourceFrames", "LoadedJob", "load_job", "parse_job",
           "load_meshes", "sequence_source", "masks_source", "load_2d_source", "LIMITS"]

# The format new job files are written in, and the formats this reader accepts: {format string: version}.
FORMAT = "sketch-transfer-job/2"
FORMATS = {"sketch-transfer-job/1": 1, "sketch-transfer-job/2": 2}
# Options whose default is not the core's in an older format: a job of that format that does not
# give the option runs with this value, so it keeps the result it had when it was written
# (docs/job-format.md, "Format versions"). Format 2 made the gradient-domain transfer the default.
FORMAT_DEFAULTS = {1: {"transfer": "mvc"}, 2: {}}

# Counts beyond these are refused: a job file is written by a person or a small script, and a typo
# (an extra zero, a generated loop gone wrong) should fail in a second, not after an hour.
LIMITS = {
    "sources": 64,
    "frames": 100_000,
    "pairs": 512,
    "points": 100_000,
    "planes": 64,
    "keys": 4096,
    "inbetweens": 1000,
    "output_frames": 1_000_000,
}

TOP_KEYS = ("format", "target", "sources", "pairs", "keyframes", "inbetweens", "options", "outputs", "name",
            "comment")
TIMELINE_KEYS = ("offset", "step", "loop")
SOURCE_KEYS = ("name", "frames") + TIMELINE_KEYS
SOURCE_KINDS = ("frames", "contours", "masks", "svg")
# 2D sources (SPEC §7): the keys each kind takes besides its own
SOURCE_2D_COMMON = ("marker", "plane", "apex_height", "points")
SOURCE_2D_EXTRA = {"contours": (), "masks": ("threshold", "channel"), "svg": ("tolerance",)}
SIDE_MARKERS = ("top", "bottom", "left", "right")
PLANE_KEYS = ("origin", "x_axis", "y_axis", "scale")
DEFAULT_MASK_POINTS = 200
TARGET_KEYS = ("mesh",)
OUTPUT_KEYS = ("frames", "report")
DEFAULT_OUTPUTS = {"frames": "frame_{index:04d}.obj", "report": "report.json"}


class JobError(ValueError):
    """An invalid job: ``str(e)`` is one line starting with the field path; ``field`` is that path."""

    def __init__(self, message, field=None):
        # the last guard of "one readable line": values are cut where they are quoted, this cuts
        # whatever a message still carries (a 10 MB name, a path)
        super().__init__(limits.clip(message, 1000))
        self.field = field


def _fail(path, sentence):
    raise JobError(f"{path}: {sentence}" if path else sentence, path)


_show = engine._show


class Source:
    """One source animation on the output timeline.

    name         how pairs refer to it
    frames       per frame, the OBJ file (absolute path) or, for a 2D source, what the frame was read
                 from (a mask or SVG file, or 'contours.json#k'); frames[0] is the rest pose
    frames_spec  the job's "frames" (or "contours", "masks", "svg") value as written
    kind         'frames' (3D OBJ frames) or 'contours', 'masks', 'svg' (2D, SPEC §7)
    spec         for a 2D source, the validated loader arguments: marker, plane, apex_height, points,
                 and threshold/channel (masks) or tolerance (svg); None for 3D
    offset, step, loop   the placement on the timeline (:meth:`frame_at`)
    """

    __slots__ = ("name", "frames", "frames_spec", "kind", "spec", "offset", "step", "loop", "contours")

    def __init__(self, name, frames, frames_spec=None, *, kind="frames", spec=None, offset=0.0, step=1.0,
                 loop=False):
        self.name = name
        self.frames = list(frames)
        self.frames_spec = frames_spec
        self.kind = kind
        self.spec = spec
        self.offset = offset
        self.step = step
        self.loop = loop
        self.contours = None  # contour JSON read during validation, reused by load_meshes

    @property
    def is_2d(self):
        return self.kind != "frames"

    @property
    def end(self):
        """The timeline position just after the hold of the last frame: offset + step * frames."""
        return self.offset + self.step * len(self.frames)

    def frame_at(self, t):
        """The source frame shown at timeline frame t: floor((t - offset) / step), held at 0 before
        the start and at the last frame after the end, or taken modulo the frame count if the source
        loops. The 1e-9 keeps t = offset + i * step on frame i despite rounding of a fractional step."""
        i = math.floor((t - self.offset) / self.step + 1e-9)
        n = len(self.frames)
        if self.loop:
            return i % n
        return min(max(i, 0), n - 1)

    def __repr__(self):
        where = "" if (self.offset, self.step, self.loop) == (0.0, 1.0, False) else \
            f", offset {self.offset:g}, step {self.step:g}" + (", loop" if self.loop else "")
        return f"Source({self.name!r}, {self.kind}, {len(self.frames)} frames{where})"


class Job:
    """A validated job.

    path          the job file (absolute), or None for a job built in code
    format        its "format" string; format_version its number (1 or 2: FORMATS)
    base_dir      folder the relative paths were resolved against
    target_mesh   absolute path of the target OBJ
    sources       list of Source (3D or 2D)
    pairs         engine pair dicts (source = index), normalized by engine.normalize_pair
    pair_names    a label per pair ("name" in the job, or "pair k")
    keyframes     list of timeline frames to evaluate, in order (Source.frame_at maps them to each
                  source's own frame)
    timeline_length  frames of the timeline: the largest Source.end, rounded up (at least 1)
    inbetweens    in-between frames between consecutive key frames (>= 0)
    options       engine option dict: the keys the job gives, plus its format's FORMAT_DEFAULTS
                  (a format-1 job without "transfer" gets "mvc")
    outputs       {"frames": pattern with {index}, "report": name}, relative to the output folder
    warnings      sentences about ignored or questionable input
    """

    def __init__(self):
        self.path = None
        self.base_dir = None
        self.format = FORMAT
        self.format_version = FORMATS[FORMAT]
        self.name = None
        self.target_mesh = None
        self.sources = []
        self.pairs = []
        self.pair_names = []
        self.keyframes = []
        self.keyframes_spec = "all"
        self.timeline_length = 0
        self.inbetweens = 0
        self.options = {}
        self.options_spec = {}
        self.outputs = dict(DEFAULT_OUTPUTS)
        self.warnings = []

    @property
    def output_frame_count(self):
        k = len(self.keyframes)
        return k + self.inbetweens * max(k - 1, 0)

    def frame_name(self, index):
        return self.outputs["frames"].format(index=index)


# ------------------------------------------------------------------------------------------------
# Reading JSON
# ------------------------------------------------------------------------------------------------

def _no_duplicates(pairs):
    seen = {}
    for key, value in pairs:
        if key in seen:
            raise JobError(f"duplicate key {limits.short_repr(key)} in one object (JSON keys must be unique)",
                           limits.clip(key))
        seen[key] = value
    return seen


def load_job(path):
    """Reads and validates a job file. Raises JobError (one line) or nothing."""
    limits.check_file_size(path, limits.MAX_JOB_BYTES, "the job file", JobError)
    try:
        with open(path, "rb") as f:
            raw = limits.read_limited(f, limits.MAX_JOB_BYTES, "the job file", path, JobError)
    except FileNotFoundError:
        raise JobError(f"{path}: job file not found") from None
    except OSError as e:
        raise JobError(f"{path}: cannot read the job file ({e.strerror})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise JobError(f"{path}: the job file is not UTF-8 text (byte {e.start})") from None
    try:
        data = json.loads(text, object_pairs_hook=_no_duplicates)
    except json.JSONDecodeError as e:
        raise JobError(f"{path}:{e.lineno}:{e.colno}: invalid JSON: {e.msg}") from None
    except JobError as e:
        raise JobError(f"{path}: {e}", e.field) from None
    except RecursionError:
        raise JobError(f"{path}: invalid JSON: nested too deeply") from None
    except ValueError as e:  # an integer of more than 4300 digits (Python's int_max_str_digits)
        raise JobError(f"{path}: invalid JSON: {limits.clip(e)}") from None
    job = parse_job(data, os.path.dirname(os.path.abspath(path)))
    job.path = os.path.abspath(path)
    return job


# ------------------------------------------------------------------------------------------------
# Validation
# ------------------------------------------------------------------------------------------------

def _require_dict(v, path, allowed):
    if not isinstance(v, dict):
        _fail(path, f"expected an object {{...}}, got {_show(v)}")
    for key in v:
        if key not in allowed:
            listed = ", ".join(repr(a) for a in allowed)
            key = limits.clip(key)  # a 10 MB key is named by its first 80 characters
            _fail(f"{path}.{key}" if path else key, f"unknown key (known keys here: {listed})")
    return v


def _require_list(v, path, *, minimum=0, limit=None):
    if not isinstance(v, list):
        _fail(path, f"expected a list, got {_show(v)}")
    if len(v) < minimum:
        _fail(path, f"expected at least {minimum} entr{'y' if minimum == 1 else 'ies'}, got {len(v)}")
    if limit is not None and len(v) > limit:
        _fail(path, f"{len(v)} entries is more than this version accepts ({limit})")
    return v


def _input_path(value, path, base_dir):
    if not isinstance(value, str) or not value:
        _fail(path, f"expected a file path (string), got {_show(value)}")
    full = os.path.normpath(os.path.join(base_dir, os.path.expanduser(value)))
    if not os.path.isfile(full):
        _fail(path, f"file not found: {full}" + ("" if not os.path.isdir(full) else " (it is a folder)"))
    return full


def _output_name(value, path, *, pattern):
    """A relative name inside the output folder: no absolute path, no '..', no empty component."""
    if not isinstance(value, str) or not value.strip():
        _fail(path, f"expected a relative file name (string), got {_show(value)}")
    if os.path.isabs(value) or value.startswith(("/", "\\", "~")) or (len(value) > 1 and value[1] == ":"):
        _fail(path, f"output names must be relative to the output folder, got {value!r}")
    parts = value.replace("\\", "/").split("/")
    if ".." in parts:
        _fail(path, f"output names must stay inside the output folder ('..' is not allowed), got {value!r}")
    if any(p in ("", ".") for p in parts):
        _fail(path, f"empty or '.' path component in {value!r}")
    if pattern:
        fields = [f for _, f, _, _ in string.Formatter().parse(value) if f is not None]
        if fields != ["index"]:
            _fail(path, f"expected a pattern with exactly one {{index}} field (e.g. 'frame_{{index:04d}}.obj'), "
                        f"got {value!r}")
        try:
            a, b = value.format(index=0), value.format(index=1)
        except (ValueError, KeyError, IndexError) as e:
            _fail(path, f"invalid pattern {value!r} ({e})")
        if a == b:
            _fail(path, f"the pattern {value!r} gives the same name to every frame")
        if not a.lower().endswith(".obj"):
            _fail(path, f"frame files must end in '.obj', got {a!r}")
    return value


def _frames(value, path, base_dir):
    """A list of paths, or one glob pattern (sorted by name); every file must exist."""
    if isinstance(value, str):
        pattern = os.path.normpath(os.path.join(base_dir, os.path.expanduser(value)))
        found = sorted(p for p in glob.glob(pattern) if os.path.isfile(p))
        if not found:
            _fail(path, f"the pattern {value!r} matches no file (looked for {pattern})")
        if len(found) > LIMITS["frames"]:
            _fail(path, f"{len(found)} frames is more than this version accepts ({LIMITS['frames']})")
        return found
    _require_list(value, path, minimum=1, limit=LIMITS["frames"])
    return [_input_path(v, f"{path}[{i}]", base_dir) for i, v in enumerate(value)]


def _check_counts(pair, path):
    """Refuses enormous lists before the engine walks them."""
    if not isinstance(pair, dict):
        return
    for side in ("source_sketch", "target_sketch"):
        sk = pair.get(side)
        if isinstance(sk, dict):
            for key in ("points", "origins"):
                pts = sk.get(key)
                if isinstance(pts, list) and len(pts) > LIMITS["points"]:
                    _fail(f"{path}.{side}.{key}", f"{len(pts)} points is more than this version accepts "
                                                  f"({LIMITS['points']})")
    for key, limit in (("source_planes", LIMITS["planes"]), ("target_planes", LIMITS["planes"]),
                       ("keys", LIMITS["keys"])):
        v = pair.get(key)
        if isinstance(v, list) and len(v) > limit:
            _fail(f"{path}.{key}", f"{len(v)} entries is more than this version accepts ({limit})")


def _check(fn, *args, **kwargs):
    """Runs one of the engine's field validators, turning its EngineError into a JobError."""
    try:
        return fn(*args, **kwargs)
    except engine.EngineError as e:
        raise JobError(str(e), e.field) from None


def _source_keys(kind):
    if kind == "frames":
        return SOURCE_KEYS
    return ("name", kind) + SOURCE_2D_COMMON + SOURCE_2D_EXTRA[kind] + TIMELINE_KEYS


def _check_source_keys(src, path, kind):
    allowed = _source_keys(kind)
    for key in src:
        if key in allowed:
            continue
        if kind == "frames" and (key in SOURCE_2D_COMMON or any(key in v for v in SOURCE_2D_EXTRA.values())):
            _fail(f"{path}.{key}", f"only 2D sources ('contours', 'masks', 'svg') take {key!r}; this source "
                                   "has 3D OBJ 'frames'")
        owners = [k for k, extra in SOURCE_2D_EXTRA.items() if key in extra]
        if owners:
            _fail(f"{path}.{key}", f"{key!r} is for {owners[0]!r} sources only, not {kind!r}")
        listed = ", ".join(repr(a) for a in allowed)
        _fail(f"{path}.{limits.clip(key)}", f"unknown key (known keys here: {listed})")


def _pattern_files(value, path, base_dir, extension):
    """The files of a folder or glob for a masks/svg source, in natural order."""
    if not isinstance(value, str) or not value:
        _fail(path, f"expected a folder or a glob pattern such as 'frames/*{extension}', got {_show(value)}")
    try:
        files = sources2d._frame_files(os.path.expanduser(value), base_dir, extension)
    except sources2d.SourceError as e:
        _fail(path, str(e))
    if len(files) > LIMITS["frames"]:
        _fail(path, f"{len(files)} frames is more than this version accepts ({LIMITS['frames']})")
    return [os.path.normpath(f) for f in files]


def _marker(value, path, frame_count):
    """A start marker (SPEC §7.1): a vertex index of frame 0, {"near": [x, y]}, one index per frame,
    or a side name; checked against the points of frame 0 when the contours are read."""
    if isinstance(value, bool):
        _fail(path, f"expected a vertex index, {{\"near\": [x, y]}}, a list of indices or a side name, got "
                    f"{_show(value)}")
    if isinstance(value, int):
        if value < 0:
            _fail(path, f"expected a vertex index >= 0, got {value}")
        return value
    if isinstance(value, str):
        return _check(engine._choice, value, path, SIDE_MARKERS)
    if isinstance(value, dict):
        _require_dict(value, path, ("near",))
        if "near" not in value:
            _fail(f"{path}.near", "missing (the pixel [x, y] nearest to the marker in frame 0)")
        near = value["near"]
        if not isinstance(near, list) or len(near) != 2:
            _fail(f"{path}.near", f"expected 2 numbers [x, y], got {_show(near)}")
        return {"near": [_check(engine._number, c, f"{path}.near[{k}]") for k, c in enumerate(near)]}
    if isinstance(value, list):
        if len(value) != frame_count:
            _fail(path, f"a marker list needs one vertex index per frame ({frame_count}), got {len(value)}")
        return [_check(engine._integer, m, f"{path}[{f}]", low=0) for f, m in enumerate(value)]
    _fail(path, f"expected a vertex index, {{\"near\": [x, y]}}, a list of indices or a side name, got "
                f"{_show(value)}")


def _plane(value, path):
    _require_dict(value, path, PLANE_KEYS)
    out = {}
    for key in ("origin", "x_axis", "y_axis"):
        if key in value:
            out[key] = list(_check(engine._vec3, value[key], f"{path}.{key}", nonzero=key != "origin"))
    if "scale" in value:
        out["scale"] = _check(engine._number, value["scale"], f"{path}.scale", low=0.0, low_open=True)
    try:
        sources2d.Plane.from_dict(out)
    except sources2d.SourceError as e:
        _fail(path, str(e))
    return out


def _parse_2d(src, path, kind, base_dir):
    """Validates the loader arguments of a 2D source; returns (frame labels, spec, cached contours)."""
    contours = None
    if kind == "contours":
        file = _input_path(src["contours"], f"{path}.contours", base_dir)
        try:
            contours, _size = sources2d.load_contours_json(file)
        except sources2d.SourceError as e:
            _fail(f"{path}.contours", str(e))
        if len(contours) > LIMITS["frames"]:
            _fail(f"{path}.contours", f"{len(contours)} frames is more than this version accepts "
                                      f"({LIMITS['frames']})")
        frames = [f"{file}#{k}" for k in range(len(contours))]
    else:
        frames = _pattern_files(src[kind], f"{path}.{kind}", base_dir, ".png" if kind == "masks" else ".svg")
    spec = {"marker": _marker(src.get("marker", 0), f"{path}.marker", len(frames)),
            "plane": _plane(src["plane"], f"{path}.plane") if "plane" in src else None,
            "apex_height": None, "points": DEFAULT_MASK_POINTS if kind == "masks" else None}
    if src.get("apex_height") is not None:
        spec["apex_height"] = _check(engine._number, src["apex_height"], f"{path}.apex_height", low=0.0,
                                     low_open=True)
    if "points" in src:
        spec["points"] = None if src["points"] is None else \
            _check(engine._integer, src["points"], f"{path}.points", low=3, high=LIMITS["points"])
    if kind == "masks":
        spec["threshold"] = _check(engine._integer, src.get("threshold", 128), f"{path}.threshold", low=0,
                                   high=255)
        spec["channel"] = _check(engine._choice, src.get("channel", "luminance"), f"{path}.channel",
                                 pngread.CHANNELS)
    if kind == "svg":
        spec["tolerance"] = _check(engine._number, src.get("tolerance", 0.25), f"{path}.tolerance", low=0.0,
                                   low_open=True)
    return frames, spec, contours


def _parse_source(src, path, base_dir, names):
    if not isinstance(src, dict):
        _fail(path, f"expected an object {{...}}, got {_show(src)}")
    kinds = [k for k in SOURCE_KINDS if k in src]
    if len(kinds) > 1:
        _fail(f"{path}.{kinds[1]}", f"a source gives exactly one of 'frames', 'contours', 'masks' or 'svg'; "
                                    f"this one also has {kinds[0]!r}")
    kind = kinds[0] if kinds else "frames"
    _check_source_keys(src, path, kind)
    if "name" not in src:
        _fail(f"{path}.name", "missing (pairs name their source by it)")
    name = src["name"]
    if not isinstance(name, str) or not name:
        _fail(f"{path}.name", f"expected a non-empty string, got {_show(name)}")
    if name in names:
        _fail(f"{path}.name", f"{name!r} is already the name of sources[{names[name]}]")
    if not kinds:
        _fail(f"{path}.frames", "missing (a list of OBJ files, or a glob pattern such as 'walk/*.obj'; or a 2D "
                                "source: 'contours', 'masks' or 'svg')")
    offset = _check(engine._number, src.get("offset", 0), f"{path}.offset")
    if abs(offset) > LIMITS["output_frames"]:
        _fail(f"{path}.offset", f"{offset:g} frames is more than this version accepts "
                                f"({LIMITS['output_frames']})")
    step = _check(engine._number, src.get("step", 1), f"{path}.step", low=0.0, low_open=True)
    if not 1e-3 <= step <= 1e4:
        _fail(f"{path}.step", f"expected timeline frames per source frame in [0.001, 10000], got {step:g}")
    loop = _check(engine._boolean, src.get("loop", False), f"{path}.loop")
    if kind == "frames":
        return Source(name, _frames(src["frames"], f"{path}.frames", base_dir), src["frames"], offset=offset,
                      step=step, loop=loop)
    frames, spec, contours = _parse_2d(src, path, kind, base_dir)
    source = Source(name, frames, src[kind], kind=kind, spec=spec, offset=offset, step=step, loop=loop)
    source.contours = contours
    return source


def sequence_source(frames, base_dir, *, offset=0.0, step=1.0, name="sequence"):
    """A 3D Source from a sequence given as a job's source is: ``frames`` a glob pattern (sorted by
    name) or a list of files, with ``offset`` and ``step``, validated by the same code as a job file's
    source (the add-on's sequence import reads its files this way). Raises JobError whose ``field`` is
    'source.frames', 'source.offset' or 'source.step'."""
    return _parse_source({"name": name, "frames": frames, "offset": offset, "step": step}, "source", base_dir, {})


def masks_source(masks, base_dir, *, offset=0.0, step=1.0, name="masks", **spec):
    """A 2D 'masks' Source (a folder or glob of PNG masks) with the 2D keys of a job's source
    (marker, plane, apex_height, points, threshold, channel), validated as in a job file: the
    add-on's mask import. Raises JobError whose ``field`` starts with 'source'."""
    return source_2d("masks", masks, base_dir, offset=offset, step=step, name=name, **spec)


def source_2d(kind, value, base_dir, *, offset=0.0, step=1.0, name=None, **spec):
    """A 2D Source of ``kind`` 'contours' (a contour JSON file), 'masks' or 'svg' (a folder or glob),
    with the 2D keys of a job's source for that kind, validated as in a job file: the add-on's 2D
    imports (PNG masks, SVG sequences, a Movie Clip's Mask written as contours). Raises JobError
    whose ``field`` starts with 'source'."""
    if kind not in SOURCE_2D_EXTRA:
        raise ValueError(f"not a 2D source kind: {kind!r}")
    src = {"name": name or kind, kind: value, "offset": offset, "step": step}
    src.update(spec)
    return _parse_source(src, "source", base_dir, {})


def load_2d_source(source, base_dir):
    """(sources2d.Source2D, {frame index: ObjMesh}) of a 2D Source: its contours read, put into
    correspondence and closed into bipyramids exactly as load_meshes does for a job."""
    return _load_2d(source, 0, base_dir, field="source")


def parse_job(data, base_dir):
    """Validates a decoded job object; relative paths are resolved against base_dir."""
    job = Job()
    job.base_dir = base_dir
    if not isinstance(data, dict):
        _fail("", f"a job is a JSON object {{\"format\": \"{FORMAT}\", ...}}, got {_show(data)}")
    _require_dict(data, "", TOP_KEYS)
    if "format" not in data:
        _fail("format", f"missing; a job file starts with \"format\": \"{FORMAT}\"")
    if not isinstance(data["format"], str) or data["format"] not in FORMATS:
        known = " or ".join(repr(f) for f in sorted(FORMATS, reverse=True))
        _fail("format", f"expected {known}, got {_show(data['format'])}")
    job.format = data["format"]
    job.format_version = FORMATS[data["format"]]
    for key in ("target", "sources", "pairs"):
        if key not in data:
            _fail(key, "missing (a job needs 'target', 'sources' and 'pairs')")
    if "name" in data:
        if not isinstance(data["name"], str):
            _fail("name", f"expected a string, got {_show(data['name'])}")
        job.name = data["name"]
    if "comment" in data and not isinstance(data["comment"], (str, list)):
        _fail("comment", f"expected a string or a list of strings, got {_show(data['comment'])}")

    # target
    target = _require_dict(data["target"], "target", TARGET_KEYS)
    if "mesh" not in target:
        _fail("target.mesh", "missing (the target OBJ file)")
    job.target_mesh = _input_path(target["mesh"], "target.mesh", base_dir)

    # sources
    sources = _require_list(data["sources"], "sources", minimum=1, limit=LIMITS["sources"])
    names = {}
    for i, src in enumerate(sources):
        source = _parse_source(src, f"sources[{i}]", base_dir, names)
        names[source.name] = i
        job.sources.append(source)

    # pairs
    pairs = _require_list(data["pairs"], "pairs", minimum=1, limit=LIMITS["pairs"])
    for k, pair in enumerate(pairs):
        path = f"pairs[{k}]"
        if not isinstance(pair, dict):
            _fail(path, f"expected an object {{...}}, got {_show(pair)}")
        _check_counts(pair, path)
        if "source" not in pair:
            if len(job.sources) != 1:
                _fail(f"{path}.source", f"missing (the name of one of the {len(job.sources)} sources)")
            index = 0
        else:
            ref = pair["source"]
            if isinstance(ref, str):
                if ref not in names:
                    known = ", ".join(repr(n) for n in names)
                    _fail(f"{path}.source", f"no source is named {ref!r} (sources: {known})")
                index = names[ref]
            elif isinstance(ref, int) and not isinstance(ref, bool):
                if not 0 <= ref < len(job.sources):
                    _fail(f"{path}.source", f"there is no source {ref} ({len(job.sources)} source"
                                            f"{'s' if len(job.sources) != 1 else ''}, numbered from 0)")
                index = ref
            else:
                _fail(f"{path}.source", f"expected the name of a source, got {_show(ref)}")
        given = dict(pair)
        given["source"] = index
        try:
            normalized = engine.normalize_pair(given, k, len(job.sources), path=path)
        except engine.EngineError as e:
            raise JobError(str(e), e.field) from None
        job.pairs.append(normalized)
        job.pair_names.append(pair.get("name") or f"pair {k}")
        for side in ("source_sketch", "target_sketch"):
            sk = pair.get(side)
            if isinstance(sk, dict) and sk.get("view") is not None and sk.get("mode", "as-is") == "as-is":
                job.warnings.append(f"{path}.{side}.view is ignored for mode 'as-is'")

    # keyframes: "all" (every timeline frame, in order) or explicit timeline frames
    job.timeline_length = max(1, max(math.ceil(src.end - 1e-9) for src in job.sources))
    length = job.timeline_length
    spec = data.get("keyframes", "all")
    job.keyframes_spec = spec
    if spec == "all":
        # checked before the list is made: 100,000 frames at step 10,000 would otherwise ask for a list
        # of 10^9 frame numbers (8 GB) before being refused
        if length > LIMITS["output_frames"]:
            _fail("keyframes", f"the timeline has {length} frames, more than this version accepts "
                               f"({LIMITS['output_frames']}); check the sources' offset and step")
        job.keyframes = list(range(length))
    else:
        if isinstance(spec, str):
            _fail("keyframes", f"expected 'all' or a list of frame indices, got {_show(spec)}")
        _require_list(spec, "keyframes", minimum=1, limit=LIMITS["frames"])
        looping = any(src.loop for src in job.sources)
        last = -1
        for i, f in enumerate(spec):
            p = f"keyframes[{i}]"
            if not isinstance(f, int) or isinstance(f, bool):
                _fail(p, f"expected a frame index (integer from 0), got {_show(f)}")
            if f < 0:
                _fail(p, f"expected a frame index >= 0, got {f}")
            if f <= last:
                _fail(p, f"frame indices must increase, got {f} after {last}")
            if f >= length and not looping:
                longest = max(job.sources, key=lambda src: src.end)
                _fail(p, f"frame {f} is out of range: the timeline has {length} frame"
                         f"{'s' if length != 1 else ''} (0..{length - 1}), the end of source "
                         f"{longest.name!r}; past it every source holds its last frame (set 'loop' on a "
                         "source to repeat it)")
            last = f
        job.keyframes = list(spec)
    for src in job.sources:
        if not src.loop and job.keyframes[-1] >= src.end - 1e-9:
            job.warnings.append(f"source {src.name!r} ends at timeline frame {math.ceil(src.end - 1e-9) - 1} "
                                f"and holds its last frame until frame {job.keyframes[-1]}")

    if "inbetweens" in data:
        v = data["inbetweens"]
        if not isinstance(v, int) or isinstance(v, bool) or v < 0:
            _fail("inbetweens", f"expected an integer >= 0, got {_show(v)}")
        if v > LIMITS["inbetweens"]:
            _fail("inbetweens", f"{v} is more than this version accepts ({LIMITS['inbetweens']})")
        job.inbetweens = v
    if job.output_frame_count > LIMITS["output_frames"]:
        _fail("inbetweens", f"{job.output_frame_count} output frames is more than this version accepts "
                            f"({LIMITS['output_frames']})")

    if "options" in data:
        job.options_spec = data["options"]
        try:
            job.options = engine.normalize_options(data["options"])
        except engine.EngineError as e:
            raise JobError(str(e), e.field) from None
    for key, value in FORMAT_DEFAULTS[job.format_version].items():
        job.options.setdefault(key, value)

    if "outputs" in data:
        outputs = _require_dict(data["outputs"], "outputs", OUTPUT_KEYS)
        if "frames" in outputs:
            job.outputs["frames"] = _output_name(outputs["frames"], "outputs.frames", pattern=True)
        if "report" in outputs:
            job.outputs["report"] = _output_name(outputs["report"], "outputs.report", pattern=False)
            if not job.outputs["report"].lower().endswith(".json"):
                _fail("outputs.report", f"the report is JSON: its name must end in '.json', got "
                                        f"{job.outputs['report']!r}")
        names_used = {job.frame_name(0), job.frame_name(1)}
        if job.outputs["report"] in names_used:
            _fail("outputs.report", "the report would overwrite a frame file")
    return job


# ------------------------------------------------------------------------------------------------
# Loading the meshes a job names
# ------------------------------------------------------------------------------------------------

class SourceFrames:
    """The frames of one source on the timeline: ``frames[t]`` is the mesh the source shows at
    timeline frame t (Source.frame_at). Iterates over the timeline frames it was loaded for."""

    __slots__ = ("source", "meshes", "timeline")

    def __init__(self, source, meshes, timeline):
        self.source = source
        self.meshes = meshes          # {source frame index: ObjMesh}
        self.timeline = list(timeline)

    def __getitem__(self, t):
        return self.meshes[self.source.frame_at(t)]

    def __iter__(self):
        return iter(self.timeline)

    def __len__(self):
        return len(self.timeline)

    def __contains__(self, t):
        return t in self.timeline

    def index(self, t):
        """The source's own frame index shown at timeline frame t."""
        return self.source.frame_at(t)


class LoadedJob:
    """The meshes of a job: the target (objio.ObjMesh) and, per source, what it shows at each key frame
    of the timeline (``source_frames[s][t]``, a SourceFrames or, for jobs built in code, a plain dict
    {frame: ObjMesh}) and its rest frame (``rest(s)``, the source's frame 0). ``sources2d[s]`` is the
    sources2d.Source2D of a 2D source (contours, markers, plane, apex height), None for a 3D one."""

    def __init__(self, target, source_frames, seconds=0.0, warnings=(), rests=None, sources_2d=None):
        self.target = target
        self.source_frames = source_frames
        self.seconds = seconds
        self.warnings = list(warnings)
        self.rests = rests
        self.sources2d = sources_2d if sources_2d is not None else [None] * len(source_frames)

    def rest(self, s):
        return self.rests[s] if self.rests is not None else self.source_frames[s][0]


def _read(path, field):
    try:
        return objio.read_obj(path)
    except objio.ObjError as e:
        raise JobError(f"{field}: {e}", field) from None
    except OSError as e:
        raise JobError(f"{field}: cannot read {path} ({e.strerror})", field) from None


def _read_contours(src, field, base_dir):
    kind = src.kind
    try:
        if kind == "contours":
            if src.contours is not None:
                return src.contours
            return sources2d.load_contours_json(src.frames[0].rsplit("#", 1)[0])[0]
        if kind == "masks":
            return sources2d.load_mask_contours(os.path.expanduser(src.frames_spec), base_dir,
                                                src.spec["threshold"], src.spec["channel"])[0]
        return sources2d.load_svg_contours(os.path.expanduser(src.frames_spec), base_dir,
                                           src.spec["tolerance"])[0]
    except sources2d.SourceError as e:
        _fail(f"{field}.{kind}", str(e))


def _load_2d(src, s, base_dir, field=None):
    """Reads a 2D source and builds its bipyramid frames (SPEC §7); returns (Source2D, {index: ObjMesh}).
    Needs the compiled core (tracing, correspondence and bipyramids run in C). Errors name
    ``field`` (default "sources[s]")."""
    field = field or f"sources[{s}]"
    contours = _read_contours(src, field, base_dir)
    if len(contours) != len(src.frames):
        _fail(f"{field}.{src.kind}", f"{len(contours)} frames were read but {len(src.frames)} were found when "
                                     "the job was checked; did the files change?")
    marker = src.spec["marker"]
    if isinstance(marker, int) and marker >= len(contours[0]):
        _fail(f"{field}.marker", f"vertex {marker} does not exist: frame 0 has {len(contours[0])} points "
                                 f"(0..{len(contours[0]) - 1})")
    if isinstance(marker, list):
        for f, (m, c) in enumerate(zip(marker, contours)):
            if m >= len(c):
                _fail(f"{field}.marker[{f}]", f"vertex {m} does not exist: frame {f} has {len(c)} points")
    try:
        built = sources2d.build_bipyramids(contours, marker, src.spec["plane"], src.spec["apex_height"],
                                           src.spec["points"], src.name)
    except sources2d.SourceError as e:
        _fail(field, str(e))
    n = len(built.triangles) // 3
    sizes = array("i", [3]) * n
    meshes = {f: objio.ObjMesh(positions, built.triangles, sizes, built.triangles, src.frames[f])
              for f, positions in enumerate(built.frames)}
    return built, meshes


def load_meshes(job, progress=None):
    """Reads the target, and the rest frame and the frames shown at the key frames of every source.

    3D sources: checks that every frame read has the vertex count of the source's first frame, and
    that the first frame is a triangle mesh. 2D sources: reads the contours and builds every frame's
    bipyramid (closed, outward, the same triangles in every frame). progress(message) is called once
    per source.
    """
    start = time.perf_counter()
    warnings = []
    target = _read(job.target_mesh, "target.mesh")
    if target.vertex_count == 0:
        _fail("target.mesh", f"{job.target_mesh} has no vertices")
    if target.ngon_count:
        warnings.append(f"target: {target.ngon_count} polygons with more than 3 vertices were fan-triangulated")
    if target.dropped_triangles:
        warnings.append(f"target: {target.dropped_triangles} triangles repeating a vertex were left out")
    if target.is_point_cloud:
        warnings.append(f"target: {os.path.basename(job.target_mesh)} has no faces and is used as a point cloud")
    frames, rests, built_2d = [], [], []
    for s, src in enumerate(job.sources):
        wanted = sorted({0, *(src.frame_at(t) for t in job.keyframes)})
        if src.is_2d:
            if progress:
                progress(f"building {len(src.frames)} bipyramid frame{'s' if len(src.frames) != 1 else ''} of "
                         f"2D source {src.name!r} ({src.kind})")
            built, meshes = _load_2d(src, s, job.base_dir or ".")
            meshes = {f: meshes[f] for f in wanted}
            built_2d.append(built)
        else:
            if progress:
                progress(f"reading {len(wanted)} frame{'s' if len(wanted) != 1 else ''} of source {src.name!r}")
            meshes = _load_3d(src, s, wanted, warnings)
            built_2d.append(None)
        frames.append(SourceFrames(src, meshes, job.keyframes))
        rests.append(meshes[0])
    return LoadedJob(target, frames, time.perf_counter() - start, warnings, rests, built_2d)


def _load_3d(src, s, wanted, warnings):
    meshes = {}
    for f in wanted:
        path = src.frames[f]
        field = f"sources[{s}].frames[{f}]"
        m = _read(path, field)
        if f == 0:
            if m.is_point_cloud:
                _fail(field, f"{path} has no faces; a source must be a triangle mesh (its rest frame is "
                             "the cage of the mean value coordinates)")
            if m.ngon_count:
                warnings.append(f"source {src.name!r}: {m.ngon_count} polygons of the rest frame were "
                                "fan-triangulated")
            if m.dropped_triangles:
                warnings.append(f"source {src.name!r}: {m.dropped_triangles} triangles repeating a vertex "
                                "were left out of the rest frame")
        elif m.vertex_count != meshes[0].vertex_count:
            _fail(field, f"{path} has {m.vertex_count} vertices but the first frame "
                         f"{src.frames[0]} has {meshes[0].vertex_count}; all frames of a source need the "
                         "same vertices in the same order")
        meshes[f] = m
    return meshes
