# SPDX-License-Identifier: GPL-3.0-or-later
"""Command line: ``python3 -m sketch_transfer run JOB.json --out DIR`` (and ``check``, ``demo``).

run    validates the job, reads the meshes, binds, evaluates every key frame (and in-betweens) and
       writes DIR/frame_0000.obj ... and DIR/report.json. Everything is written into a temporary
       folder next to DIR that is renamed to DIR only when the whole run succeeded, so a failed or
       interrupted run leaves nothing behind.
check  validates the job and reads its meshes, without the compiled core; writes nothing.
demo   a transfer between two meshes generated in code: a thin bending tube drives a thicker,
       longer, differently tessellated tube. Prints what it did and writes the frames like run.
merge, farm slurm, run --range: a shot in pieces on a render farm (farm.py, docs/farm.md).

Exit status: 0 success; 2 invalid job, arguments or input files (one line on stderr naming the
field); 1 the engine failed for another reason or the output could not be written; 130 interrupted.
Progress goes to stderr unless --quiet; stdout stays empty except for `demo`'s summary.
"""

import argparse
import json
import math
import os
import shutil
import sys
import tempfile
import time
from array import array

from . import engine, farm, jobfile, limits, objio, shapes

PROG = "sketch-transfer"
REPORT_FORMAT = "sketch-transfer-report/1"

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_INVALID = 2
EXIT_INTERRUPTED = 130


class CliError(Exception):
    def __init__(self, message, code):
        super().__init__(message)
        self.code = code


class _Log:
    """Progress lines on stderr; silent with --quiet."""

    def __init__(self, quiet, stream=None):
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self._stage = None
        self._last = 0.0

    def __call__(self, message):
        if not self.quiet:
            print(f"{PROG}: {message}", file=self.stream, flush=True)

    def progress(self, stage, fraction):
        """The engine's progress callback: one line per stage, and every second within a long one."""
        if self.quiet:
            return None
        now = time.monotonic()
        if stage != self._stage or now - self._last >= 1.0:
            print(f"{PROG}:   {stage} {100.0 * fraction:3.0f}%", file=self.stream, flush=True)
            self._stage = stage
            self._last = now
        return None


# ------------------------------------------------------------------------------------------------
# Output folder: built aside, renamed into place on success
# ------------------------------------------------------------------------------------------------

def _is_previous_result(folder):
    """True if the folder holds only what a run writes: .obj frames and .json files, one of them a
    sketch-transfer report. Such a folder is replaced by a new run without --force."""
    found_report = False
    for root, _dirs, files in os.walk(folder):
        for name in files:
            lower = name.lower()
            if lower.endswith(".obj"):
                continue
            if not lower.endswith(".json"):
                return False
            try:
                with open(os.path.join(root, name), "rb") as f:
                    head = f.read(200)
            except OSError:
                return False
            if REPORT_FORMAT.encode() in head:
                found_report = True
    return found_report


class _Staging:
    def __init__(self, out_dir, force):
        self.out_dir = os.path.abspath(out_dir)
        self.force = force
        self.created_parents = []
        self.temp = None

    def check(self):
        out = self.out_dir
        if os.path.islink(out):
            raise CliError(f"--out {out}: is a symbolic link; give the folder it points to", EXIT_INVALID)
        if os.path.exists(out):
            if not os.path.isdir(out):
                raise CliError(f"--out {out}: exists and is not a folder", EXIT_INVALID)
            if os.listdir(out) and not self.force and not _is_previous_result(out):
                raise CliError(f"--out {out}: the folder holds files that are not a previous result of this "
                               "program; remove them or pass --force", EXIT_INVALID)

    def open(self):
        parent = os.path.dirname(self.out_dir)
        missing = []
        p = parent
        while p and not os.path.isdir(p):
            missing.append(p)
            p = os.path.dirname(p)
        try:
            for d in reversed(missing):
                os.mkdir(d)
                self.created_parents.append(d)
            self.temp = tempfile.mkdtemp(prefix=f".{os.path.basename(self.out_dir)}.partial-", dir=parent)
            umask = os.umask(0o022)
            os.umask(umask)
            os.chmod(self.temp, 0o777 & ~umask)  # mkdtemp makes it private; the result is an ordinary folder
        except OSError as e:
            self.abort()
            raise CliError(f"--out {self.out_dir}: cannot create the output folder ({e.strerror})", EXIT_FAILED)
        return self.temp

    def commit(self):
        out = self.out_dir
        old = None
        if os.path.isdir(out):
            old = tempfile.mkdtemp(prefix=f".{os.path.basename(out)}.old-", dir=os.path.dirname(out))
            os.rmdir(old)
            os.rename(out, old)
        try:
            os.rename(self.temp, out)
        except OSError:
            if old:
                os.rename(old, out)
            raise
        self.temp = None
        if old:
            shutil.rmtree(old, ignore_errors=True)

    def abort(self):
        if self.temp:
            shutil.rmtree(self.temp, ignore_errors=True)
            self.temp = None
        for d in reversed(self.created_parents):
            try:
                os.rmdir(d)
            except OSError:
                break
        self.created_parents = []


# ------------------------------------------------------------------------------------------------
# The run
# ------------------------------------------------------------------------------------------------

def _max_displacement(positions, rest):
    """Largest |V_i - X_i| over the vertices."""
    if not positions:
        return 0.0
    dx = map(float.__sub__, positions[0::3], rest[0::3])
    dy = map(float.__sub__, positions[1::3], rest[1::3])
    dz = map(float.__sub__, positions[2::3], rest[2::3])
    return math.sqrt(max(map(lambda a, b, c: a * a + b * b + c * c, dx, dy, dz)))


def execute(job, loaded, out_dir, *, log, force=False, span=None):
    """Binds and evaluates a validated, loaded job; writes the frames and the report into out_dir.
    span (start, stop): write only output frames start .. stop-1 (farm.py; key frames outside it
    are evaluated only when an in-between inside it needs them). Returns the report dict. Raises CliError, engine.EngineError, OSError or KeyboardInterrupt; in
    every such case nothing is left at out_dir (or it keeps what it held before)."""
    staging = _Staging(out_dir, force)
    staging.check()
    t_start = time.perf_counter()
    target = engine.Mesh(loaded.target.positions, loaded.target.triangles)
    sources = [engine.Mesh(loaded.rest(s).positions, loaded.rest(s).triangles) for s in range(len(job.sources))]
    diag = target.diagonal()

    log(f"binding {len(job.pairs)} pair{'s' if len(job.pairs) != 1 else ''}: target {target.vertex_count} vertices"
        + (f", {target.triangle_count} triangles" if target.triangles is not None else " (point cloud)")
        + "; " + ", ".join(f"source {src.name!r} {sources[s].vertex_count} vertices"
                           for s, src in enumerate(job.sources)))
    binding = engine.bind(target, sources, job.pairs, job.options, log.progress, names=job.pair_names)
    try:
        info = binding.info()
        rows = _rows_note(info)
        log(f"bound in {binding.bind_seconds:.2f} s: {info['covered_vertex_count']} of {target.vertex_count} "
            f"target vertices covered, "
            + (rows if rows else f"{info['weight_nonzeros']} weights"
               + (f" and {info['weight_far_entries']} far-field terms" if info["weight_far_entries"] else "")))
        binding.set_progress(None)  # per-frame stage lines would drown the frame lines
        temp = staging.open()
        try:
            report = _evaluate(job, loaded, binding, temp, log, diag, span)
            report["seconds"]["bind"] = binding.bind_seconds
            report["seconds"]["read"] = loaded.seconds
            report["seconds"]["total"] = time.perf_counter() - t_start + loaded.seconds
            _write_report(os.path.join(temp, job.outputs["report"]), report)
            staging.commit()
        except BaseException:
            staging.abort()
            raise
    finally:
        binding.close()
    log(f"wrote {report['counts']['output_frames']} frames and {job.outputs['report']} to {staging.out_dir}")
    return report


def _evaluate(job, loaded, binding, temp, log, diag, span=None):
    target = loaded.target
    rest = target.positions
    n_keys = len(job.keyframes)
    total = job.output_frame_count
    first, stop = span if span is not None else (0, total)
    period = job.inbetweens + 1  # output index of key frame k is k * period
    frames = []
    key_seconds = []
    between_seconds = []
    write_seconds = 0.0
    index = 0
    previous = None

    def emit(positions, entry, seconds):
        nonlocal index, write_seconds
        if not first <= index < stop:
            index += 1
            return
        name = job.frame_name(index)
        start = time.perf_counter()
        objio.write_obj(os.path.join(temp, name), positions, target)
        write_seconds += time.perf_counter() - start
        entry.update({"file": name, "seconds": seconds, "max_displacement": _max_displacement(positions, rest)})
        frames.append(entry)
        log(f"  {index + 1}/{total} {name} ({1e3 * seconds:.1f} ms)")
        index += 1

    for k, f in enumerate(job.keyframes):
        # Key k is needed for itself or for an in-between of the spans before and after it.
        if not (first - period < k * period < stop - 1 + period):
            index += period if k else 1
            previous = None
            continue
        positions = [loaded.source_frames[s][f].positions for s in range(len(job.sources))]
        current = binding.frame(positions)
        key_seconds.append(binding.frame_seconds[-1])
        if previous is not None:
            for j in range(1, job.inbetweens + 1):
                if not first <= index < stop:
                    index += 1
                    continue
                t = j / (job.inbetweens + 1)
                between = binding.inbetween(previous, current, t)
                between_seconds.append(binding.frame_seconds[-1])
                emit(between, {"keyframe": None, "between": [job.keyframes[k - 1], f], "t": t},
                     between_seconds[-1])
        elif k:
            index += job.inbetweens  # the in-betweens before key k are outside the span
        emit(current, {"keyframe": f}, key_seconds[-1])
        previous = current

    info = binding.info()
    all_seconds = key_seconds + between_seconds
    stages = dict(info["seconds"])
    warnings = list(job.warnings) + list(loaded.warnings)
    uncovered = info["target_vertex_count"] - info["covered_vertex_count"]
    followed = info.get("followed_vertex_count", 0) + info.get("rigid_vertex_count", 0)
    if uncovered and followed:
        warnings.append(f"{uncovered} of {info['target_vertex_count']} target vertices are in no target region; "
                        f"{info.get('followed_vertex_count', 0)} follow their covered neighbours"
                        + (f" and {info['rigid_vertex_count']} move rigidly with the nearest covered component"
                           if info.get("rigid_vertex_count") else ""))
    elif uncovered:
        warnings.append(f"{uncovered} of {info['target_vertex_count']} target vertices are in no target ROI and "
                        "keep their rest position")
    for c in info.get("rigid_components", []):
        warnings.append(f"target component {c['component']} ({c['vertex_count']} vertices, first vertex "
                        f"{c['first_vertex']}) is reached by no sketch; it follows component {c['follows']} rigidly")
    gradient = info["transfer"] == "gradient"
    if _effective_options(job.options)["transfer"] == "gradient" and not gradient:
        warnings.append("the target is a point cloud: the gradient transfer needs triangles, so the MVC transfer "
                        "ran (docs/point-clouds.md)")
    # Under the gradient transfer the MVC rows only pull their vertex toward its MVC position
    # (weighted by how reliable the row is): a rejected or fallback row pulls with weight 0 and its
    # vertex is placed by the gradients alone.
    placed = "; under the gradient transfer these vertices are placed by the carried gradients alone" \
        if gradient else ""
    if info["rejected_rows"]:
        warnings.append(f"{info['rejected_rows']} weight rows were rejected by the extrapolation guard "
                        "(target vertices far outside their pair's cage)" + placed)
    if info["fallback_rows"]:
        warnings.append(f"{info['fallback_rows']} weight rows used the keep-centroid or Shepard fallback" + placed)
    pairs = []
    for k in range(binding.pair_count):
        p = binding.pair_info(k)
        p = {"name": job.pair_names[k], **p}
        p["source"] = job.sources[p["source"]].name
        pairs.append(p)
        if p.get("target_component", -1) >= 0 and p["target_component_size"] < info["target_vertex_count"]:
            warnings.append(f"pair {job.pair_names[k]!r}: its target sketch lies on component "
                            f"{p['target_component']} ({p['target_component_size']} of "
                            f"{info['target_vertex_count']} vertices); its region grows only there")
        if p["rejected_rows"]:
            warnings.append(f"pair {job.pair_names[k]!r}: {p['rejected_rows']} weight rows rejected by the "
                            "extrapolation guard")
    largest = max((fr["max_displacement"] for fr in frames), default=0.0)
    report = {
        "format": REPORT_FORMAT,
        "job": job.path,
        "seconds": {
            "bind": None,
            "per_frame": sum(all_seconds) / len(all_seconds) if all_seconds else 0.0,
            "per_keyframe": sum(key_seconds) / len(key_seconds) if key_seconds else 0.0,
            "per_inbetween": sum(between_seconds) / len(between_seconds) if between_seconds else 0.0,
            "write": write_seconds,
            "read": None,
            "total": None,
            "stages": stages,
        },
        "counts": {
            "target_vertices": target.vertex_count,
            "target_triangles": target.triangle_count,
            "target_polygons": target.polygon_count,
            "sources": [{"name": src.name, "vertices": loaded.rest(s).vertex_count,
                         "triangles": loaded.rest(s).triangle_count, "frames": len(src.frames)}
                        for s, src in enumerate(job.sources)],
            "pairs": binding.pair_count,
            "keyframes": n_keys,
            "inbetweens_per_interval": job.inbetweens,
            "output_frames": len(frames),
            "covered_vertices": info["covered_vertex_count"],
            "uncovered_vertices": uncovered,
            "followed_vertices": info.get("followed_vertex_count", 0),
            "rigid_vertices": info.get("rigid_vertex_count", 0),
            "target_components": info.get("component_count", 0),
            "weight_nonzeros": info["weight_nonzeros"],
            "weight_far_entries": info["weight_far_entries"],
            "fallback_rows": info["fallback_rows"],
            "rejected_rows": info["rejected_rows"],
            "matrix_nonzeros": info["matrix_nonzeros"],
            "invalid_tetrahedra": info["invalid_tetrahedra"],
            "frames_evaluated": info["frames_evaluated"],
            "gradient_incompatible": info["gradient_incompatible"],
            "gradient_uncovered": info["gradient_uncovered"],
        },
        "transfer": info["transfer"],
        # "rows: none, gradient transfer" when no MVC row was computed (gradient_anchor "surface" or "fit"): the
        # rejected and fallback counts are 0 because no row exists, not because every row passed
        "weight_rows": "none, gradient transfer" if _rows_note(info) else "mvc",
        "job_format": job.format,
        "displacement": {"max": largest, "max_relative": largest / diag if diag > 0 else 0.0,
                         "bbox_diagonal": diag},
        "options": _effective_options(job.options),
        "warnings": warnings,
        "pairs": pairs,
        "frames": frames,
    }
    if span is not None:
        report["range"] = {"start": first, "stop": stop, "total": total}
    return report


def _rows_note(info):
    """'rows: none, gradient transfer' when the bind computed no MVC weight row (the gradient transfer with
    gradient_anchor "surface" or "fit"), else None."""
    if info["transfer"] == "gradient" and info["weight_nonzeros"] == 0 and info["covered_vertex_count"] > 0:
        return "rows: none, gradient transfer"
    return None


def _effective_options(given):
    """The core's defaults with the job's options applied (what the run actually used)."""
    options = engine.options_defaults()
    for key, value in given.items():
        if key == "smoothing":
            options["smoothing"] = {**options["smoothing"], **value}
        else:
            options[key] = value
    return options


def planned_transfer(job, target):
    """(the transfer a run of ``job`` on ``target`` uses, why): what ``check`` says and the report's
    ``transfer`` confirms. A format-1 job without ``transfer`` runs "mvc" (jobfile.FORMAT_DEFAULTS);
    a point-cloud target always runs "mvc" (the gradient transfer needs triangles). (None, why) when
    the compiled core, which holds the default, does not load."""
    spec = job.options_spec if isinstance(job.options_spec, dict) else {}
    why = "set in the job's options" if "transfer" in spec else f"the default of job format {job.format_version}"
    asked = job.options.get("transfer")
    if asked is None:
        try:
            asked = engine.options_defaults()["transfer"]
        except engine.CoreUnavailableError:
            return None, "the compiled core does not load"
    if asked == "gradient" and target.is_point_cloud:
        return "mvc", "the target is a point cloud; the gradient transfer needs triangles"
    return asked, why


def _write_report(path, report):
    directory = os.path.dirname(path)
    if directory:
        os.makedirs(directory, exist_ok=True)
    with open(path, "w", encoding="utf-8") as f:
        json.dump(report, f, indent=1, allow_nan=False)
        f.write("\n")


# ------------------------------------------------------------------------------------------------
# Demo: two tubes generated in code
# ------------------------------------------------------------------------------------------------

def _obj_from_arrays(positions, triangles, path):
    m = objio.ObjMesh(positions, triangles, array("i", [3]) * (len(triangles) // 3), triangles, path)
    return m


def demo_job(frames=24):
    """The demo as a (Job, LoadedJob): a bending tube (radius 0.2, length 2, 16 x 20) drives a tube
    of radius 0.35, length 2.4, 24 x 30, standing 1.5 to the side."""
    length_s, length_t, xt = 2.0, 2.4, 1.5
    src_pos, src_tri = shapes.tube(0.2, length_s, 20, 16)
    tgt_pos, tgt_tri = shapes.tube(0.35, length_t, 30, 24, centre_x=xt)
    job = jobfile.Job()
    job.name = "demo: bending tube -> thicker tube"
    job.target_mesh = "<generated: tube r=0.35 L=2.4, 24x30>"
    job.sources = [jobfile.Source("bending-tube", [f"<generated frame {f}>" for f in range(frames)])]
    pair = {
        "source": 0,
        "source_sketch": {"points": [[0.0, length_s * i / 4, 0.0] for i in range(5)], "mode": "as-is"},
        "target_sketch": {"points": [[xt, length_t * i / 4, 0.0] for i in range(5)], "mode": "as-is"},
        "source_radius": 0.5,
        "target_radius": 0.6,
    }
    job.pairs = [engine.normalize_pair(pair, 0, 1)]
    job.pair_names = ["axis"]
    job.keyframes = list(range(frames))
    job.options = {}
    meshes = {}
    for f in range(frames):
        angle = 0.5 * math.pi * 0.5 * (1.0 - math.cos(2.0 * math.pi * f / frames))  # 0 -> 90 deg -> 0
        meshes[f] = _obj_from_arrays(shapes.bend(src_pos, angle, length_s), src_tri, job.sources[0].frames[f])
    loaded = jobfile.LoadedJob(_obj_from_arrays(tgt_pos, tgt_tri, job.target_mesh), [meshes])
    return job, loaded


# ------------------------------------------------------------------------------------------------
# Entry point
# ------------------------------------------------------------------------------------------------

def _positive_int(text):
    # digits beyond 12 are refused before int(): a 10 MB argument neither converts nor is echoed whole
    try:
        if len(text.strip()) > 12:
            raise ValueError
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number in [1, {limits.MAX_INDEX}], got "
                                         f"{limits.short_repr(text)}") from None
    if not 1 <= v <= limits.MAX_INDEX:
        raise argparse.ArgumentTypeError(f"expected a whole number in [1, {limits.MAX_INDEX}], got {v}")
    return v


def _parser():
    p = argparse.ArgumentParser(prog="python3 -m sketch_transfer",
                                description="Sketch Transfer: reuse animation on a new character through stroke pairs.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    run = sub.add_parser("run", help="run a job file", description="Run a job: write DIR/frame_NNNN.obj and DIR/report.json.")
    run.add_argument("job", metavar="JOB.json")
    run.add_argument("--out", required=True, metavar="DIR", help="output folder (created; an existing one must be empty or hold a previous result, unless --force)")
    run.add_argument("--frames", type=_positive_int, metavar="N", help="evaluate only the first N key frames")
    run.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    run.add_argument("--force", action="store_true", help="replace DIR whatever it holds (only once the run succeeded)")
    run.add_argument("--range", type=farm.parse_range, metavar="A:B",
                     help="write only output frames A .. B-1, byte-identical to a whole run (docs/farm.md)")
    check = sub.add_parser("check", help="validate a job file (its options through the compiled core, as run does) and read its meshes")
    check.add_argument("job", metavar="JOB.json")
    check.add_argument("--quiet", action="store_true")
    demo = sub.add_parser("demo", help="a transfer between two generated tubes")
    demo.add_argument("--out", required=True, metavar="DIR")
    demo.add_argument("--frames", type=_positive_int, metavar="N", help="evaluate only the first N key frames")
    demo.add_argument("--quiet", action="store_true")
    demo.add_argument("--force", action="store_true")
    farm.add_commands(sub)
    return p


def _engine_exit(e):
    if e.status in ("argument", "geometry"):
        return EXIT_INVALID
    if e.status == "cancelled":
        return EXIT_INTERRUPTED
    return EXIT_FAILED


def _limit(job, frames):
    if frames is not None and frames < len(job.keyframes):
        job.keyframes = job.keyframes[:frames]


def main(argv=None):
    args = _parser().parse_args(argv)
    log = _Log(getattr(args, "quiet", False))

    def error(message, code):
        print(f"{PROG}: error: {message}", file=sys.stderr, flush=True)
        return code

    try:
        if args.command == "demo":
            return _demo(args, log)
        if args.command in farm.COMMANDS:
            return farm.main(args, log)
        log(f"reading {args.job}")
        job = jobfile.load_job(args.job)
        span = None
        if args.command == "run":
            _limit(job, args.frames)
            span = farm.check_range(job, args.range)
            _Staging(args.out, args.force).check()
        loaded = jobfile.load_meshes(farm.loading_view(job, span), log)
        log(f"read the target and {sum(len(f) for f in loaded.source_frames)} source frames in {loaded.seconds:.2f} s")
        if args.command == "check":
            for w in job.warnings + loaded.warnings:
                log(f"warning: {w}")
            transfer, why = planned_transfer(job, loaded.target)
            log(f"{args.job}: valid ({len(job.pairs)} pairs, {len(job.keyframes)} key frames, "
                f"{job.output_frame_count} output frames; transfer "
                + (f"{transfer!r}: {why})" if transfer else f"unknown: {why})"))
            return EXIT_OK
        report = execute(job, loaded, args.out, log=log, force=args.force, span=span)
        for w in report["warnings"]:
            log(f"warning: {w}")
        return EXIT_OK
    except jobfile.JobError as e:
        return error(str(e), EXIT_INVALID)
    except CliError as e:
        return error(str(e), e.code)
    except engine.EngineError as e:
        return error(str(e), _engine_exit(e))
    except MemoryError:
        return error("out of memory", EXIT_FAILED)
    except KeyboardInterrupt:
        return error("interrupted; no output was written", EXIT_INTERRUPTED)
    except OSError as e:
        where = f" ({e.filename})" if e.filename else ""
        return error(f"cannot write the output{where}: {e.strerror or e}", EXIT_FAILED)


def _demo(args, log):
    job, loaded = demo_job()
    _limit(job, args.frames)
    report = execute(job, loaded, args.out, log=log, force=args.force)
    c, s, d = report["counts"], report["seconds"], report["displacement"]
    src = c["sources"][0]
    print(f"Sketch Transfer demo: a bending tube ({src['vertices']} vertices, {src['triangles']} triangles, "
          f"{src['frames']} frames) drives a thicker, longer tube ({c['target_vertices']} vertices, "
          f"{c['target_triangles']} triangles) through one axis sketch pair.")
    print(f"  bind {s['bind']:.3f} s, {1e3 * s['per_frame']:.2f} ms per frame (engine only), "
          f"{c['output_frames']} frames written to {os.path.abspath(args.out)}")
    system = "gradient system" if report["transfer"] == "gradient" else "smoothing matrix"
    print(f"  {report['transfer']} transfer: covered {c['covered_vertices']} of {c['target_vertices']} target "
          f"vertices; {c['weight_nonzeros']} weights; {system} {c['matrix_nonzeros']} non-zeros")
    print(f"  largest target displacement {d['max']:.4f} ({100 * d['max_relative']:.1f} % of the bounding-box "
          f"diagonal {d['bbox_diagonal']:.3f})")
    for w in report["warnings"]:
        print(f"  warning: {w}")
    return EXIT_OK
