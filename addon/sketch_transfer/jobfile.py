# SPDX-License-Identifier: GPL-3.0-or-later
"""Job files, format "sketch-transfer-job/1": parse, validate strictly, load the meshes they name.

A job is a JSON object naming a target mesh, source animations (OBJ frames), sketch pairs and
options; docs/job-format.md is its reference. Validation stops at the first problem with one line
that names the field path, e.g.

    pairs[2].target_sketch.mode: expected one of 'as-is', 'surface', 'inside', got 'inner'

Paths in a job are relative to the job file's folder (absolute input paths are allowed). Output
names (the optional "outputs" object) must stay inside the output folder: no absolute paths, no
'..'. Nothing here imports the compiled core: a job can be checked without it.
"""

import glob
import json
import os
import time
import string

from . import engine, objio

__all__ = ["FORMAT", "JobError", "Job", "Source", "LoadedJob", "load_job", "parse_job", "load_meshes", "LIMITS"]

FORMAT = "sketch-transfer-job/1"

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
SOURCE_KEYS = ("name", "frames")
FUTURE_SOURCE_KEYS = ("contours", "masks", "svg")  # 2D sources (SPEC §7), documented, not yet run
TARGET_KEYS = ("mesh",)
OUTPUT_KEYS = ("frames", "report")
DEFAULT_OUTPUTS = {"frames": "frame_{index:04d}.obj", "report": "report.json"}


class JobError(ValueError):
    """An invalid job: ``str(e)`` is one line starting with the field path; ``field`` is that path."""

    def __init__(self, message, field=None):
        super().__init__(message)
        self.field = field


def _fail(path, sentence):
    raise JobError(f"{path}: {sentence}" if path else sentence, path)


_show = engine._show


class Source:
    """One source animation: its name and frame files (absolute paths; frames[0] is the rest pose)."""

    __slots__ = ("name", "frames", "frames_spec")

    def __init__(self, name, frames, frames_spec=None):
        self.name = name
        self.frames = list(frames)
        self.frames_spec = frames_spec

    def __repr__(self):
        return f"Source({self.name!r}, {len(self.frames)} frames)"


class Job:
    """A validated job.

    path          the job file (absolute), or None for a job built in code
    base_dir      folder the relative paths were resolved against
    target_mesh   absolute path of the target OBJ
    sources       list of Source
    pairs         engine pair dicts (source = index), normalized by engine.normalize_pair
    pair_names    a label per pair ("name" in the job, or "pair k")
    keyframes     list of frame indices to evaluate, in order
    inbetweens    in-between frames between consecutive key frames (>= 0)
    options       engine option dict (only the keys the job gives)
    outputs       {"frames": pattern with {index}, "report": name}, relative to the output folder
    warnings      sentences about ignored or questionable input
    """

    def __init__(self):
        self.path = None
        self.base_dir = None
        self.name = None
        self.target_mesh = None
        self.sources = []
        self.pairs = []
        self.pair_names = []
        self.keyframes = []
        self.keyframes_spec = "all"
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
            raise JobError(f"duplicate key {key!r} in one object (JSON keys must be unique)", key)
        seen[key] = value
    return seen


def load_job(path):
    """Reads and validates a job file. Raises JobError (one line) or nothing."""
    try:
        with open(path, "rb") as f:
            raw = f.read()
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


def parse_job(data, base_dir):
    """Validates a decoded job object; relative paths are resolved against base_dir."""
    job = Job()
    job.base_dir = base_dir
    if not isinstance(data, dict):
        _fail("", f"a job is a JSON object {{\"format\": \"{FORMAT}\", ...}}, got {_show(data)}")
    _require_dict(data, "", TOP_KEYS)
    if "format" not in data:
        _fail("format", f"missing; a job file starts with \"format\": \"{FORMAT}\"")
    if data["format"] != FORMAT:
        _fail("format", f"expected {FORMAT!r}, got {_show(data['format'])}")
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
        path = f"sources[{i}]"
        if isinstance(src, dict):
            for key in FUTURE_SOURCE_KEYS:
                if key in src:
                    _fail(f"{path}.{key}", "2D sources ('contours', 'masks', 'svg') are not supported by this "
                                           "version; give the source as 3D OBJ 'frames'")
        _require_dict(src, path, SOURCE_KEYS)
        if "name" not in src:
            _fail(f"{path}.name", "missing (pairs name their source by it)")
        name = src["name"]
        if not isinstance(name, str) or not name:
            _fail(f"{path}.name", f"expected a non-empty string, got {_show(name)}")
        if name in names:
            _fail(f"{path}.name", f"{name!r} is already the name of sources[{names[name]}]")
        names[name] = i
        if "frames" not in src:
            _fail(f"{path}.frames", "missing (a list of OBJ files, or a glob pattern such as 'walk/*.obj')")
        job.sources.append(Source(name, _frames(src["frames"], f"{path}.frames", base_dir), src["frames"]))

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

    # keyframes: "all" (every frame, in order) or explicit frame indices
    counts = [len(s.frames) for s in job.sources]
    spec = data.get("keyframes", "all")
    job.keyframes_spec = spec
    if spec == "all":
        if len(set(counts)) != 1:
            i = next(i for i, c in enumerate(counts) if c != counts[0])
            _fail(f"sources[{i}].frames", f"{counts[i]} frames, but sources[0] has {counts[0]}; with keyframes "
                                          "'all' every source needs the same number of frames")
        job.keyframes = list(range(counts[0]))
    else:
        if isinstance(spec, str):
            _fail("keyframes", f"expected 'all' or a list of frame indices, got {_show(spec)}")
        _require_list(spec, "keyframes", minimum=1, limit=LIMITS["frames"])
        last = -1
        for i, f in enumerate(spec):
            p = f"keyframes[{i}]"
            if not isinstance(f, int) or isinstance(f, bool):
                _fail(p, f"expected a frame index (integer from 0), got {_show(f)}")
            if f < 0:
                _fail(p, f"expected a frame index >= 0, got {f}")
            if f <= last:
                _fail(p, f"frame indices must increase, got {f} after {last}")
            for s, c in enumerate(counts):
                if f >= c:
                    _fail(p, f"frame {f} is out of range: source {job.sources[s].name!r} has {c} frames (0..{c - 1})")
            last = f
        job.keyframes = list(spec)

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

class LoadedJob:
    """The meshes of a job: the target (objio.ObjMesh) and, per source, {frame index: ObjMesh} for the
    rest frame (0) and every key frame."""

    def __init__(self, target, source_frames, seconds=0.0, warnings=()):
        self.target = target
        self.source_frames = source_frames
        self.seconds = seconds
        self.warnings = list(warnings)

    def rest(self, s):
        return self.source_frames[s][0]


def _read(path, field):
    try:
        return objio.read_obj(path)
    except objio.ObjError as e:
        raise JobError(f"{field}: {e}", field) from None
    except OSError as e:
        raise JobError(f"{field}: cannot read {path} ({e.strerror})", field) from None


def load_meshes(job, progress=None):
    """Reads the target, and the rest frame and key frames of every source.

    Checks that every frame read has the vertex count of its source's first frame, and that the first
    frame is a triangle mesh. progress(message) is called once per source.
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
    wanted = sorted({0, *job.keyframes})
    frames = []
    for s, src in enumerate(job.sources):
        if progress:
            progress(f"reading {len(wanted)} frame{'s' if len(wanted) != 1 else ''} of source {src.name!r}")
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
        frames.append(meshes)
    return LoadedJob(target, frames, time.perf_counter() - start, warnings)
