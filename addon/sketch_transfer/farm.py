# SPDX-License-Identifier: GPL-3.0-or-later
"""Splitting a shot into pieces for a render farm, and putting the pieces back together (docs/farm.md).

run --range A:B   (cli.py) writes output frames A .. B-1 exactly as a whole run writes them. Every
                  piece binds on its own (the bind is deterministic); key frames outside the range
                  are evaluated, not written, when an in-between inside it needs them.
merge DIR...      checks that the pieces cover the output frames exactly once, copies their frames
                  into one folder and writes the combined report.
farm slurm JOB... writes one sbatch job array (one task per shot and chunk) and one merge job per
                  shot that runs after that shot's tasks succeeded; --wait follows them to the end.
                  A rerun submits only the pieces and merges whose output is missing or failed.
"""

import argparse
import copy
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import time

PIECE_PARENT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the folder holding the package
FARM_FORMAT = "sketch-transfer-farm/1"
COMMANDS = ("merge", "farm")


def _cli():
    from . import cli  # cli imports this module
    return cli


# ------------------------------------------------------------------------------------------------
# Ranges of output frames
# ------------------------------------------------------------------------------------------------

def parse_range(text):
    """'A:B' -> (A, B) with 0 <= A < B (argparse type)."""
    m = re.fullmatch(r"\s*(\d+)\s*:\s*(\d+)\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(f"expected A:B with whole numbers 0 <= A < B, got {text!r}")
    a, b = int(m.group(1)), int(m.group(2))
    if b <= a:
        raise argparse.ArgumentTypeError(f"the range {a}:{b} is empty: B must be greater than A")
    return a, b


def check_range(job, span):
    """None, or span checked against the job's output frame count."""
    if span is None:
        return None
    total = job.output_frame_count
    if span[1] > total:
        raise _cli().CliError(f"--range {span[0]}:{span[1]}: the job has {total} output frames "
                              f"(0:{total} is the whole shot)", _cli().EXIT_INVALID)
    return span


def needed_keys(job, span):
    """Indices into job.keyframes that output frames span[0] .. span[1]-1 need: the key frames in
    the range and the two key frames around each in-between in it."""
    period = job.inbetweens + 1
    start, stop = span
    return [k for k in range(len(job.keyframes)) if start - period < k * period < stop - 1 + period]


def loading_view(job, span):
    """The job to read meshes for: with a span, only the key frames the span needs are read."""
    if span is None:
        return job
    view = copy.copy(job)
    view.keyframes = [job.keyframes[k] for k in needed_keys(job, span)]
    return view


def chunks(total, count):
    """count contiguous ranges of near-equal length covering 0 .. total-1 (fewer when total < count)."""
    count = max(1, min(count, total))
    bounds = [i * total // count for i in range(count + 1)]
    return [(bounds[i], bounds[i + 1]) for i in range(count)]


def _spans_text(spans):
    return ", ".join(f"{a}..{b - 1}" if b - a > 1 else f"{a}" for a, b in spans)


# ------------------------------------------------------------------------------------------------
# Merge
# ------------------------------------------------------------------------------------------------

class FarmError(Exception):
    def __init__(self, message, code=2):
        super().__init__(message)
        self.code = code


def read_piece(folder):
    """(report path relative to the folder, report dict) of a piece folder written by run --range."""
    cli = _cli()
    if not os.path.isdir(folder):
        raise FarmError(f"{folder}: no such folder")
    candidates = []
    for root, dirs, files in os.walk(folder):
        dirs.sort()
        candidates += sorted(os.path.relpath(os.path.join(root, n), folder) for n in files
                             if n.lower().endswith(".json"))
    if "report.json" in candidates:
        candidates.remove("report.json")
        candidates.insert(0, "report.json")
    for name in candidates:
        path = os.path.join(folder, name)
        try:
            with open(path, "rb") as f:
                head = f.read(200)
                if cli.REPORT_FORMAT.encode() not in head:
                    continue
                data = json.loads((head + f.read()).decode("utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(data, dict) and data.get("format") == cli.REPORT_FORMAT:
            if not isinstance(data.get("range"), dict):
                raise FarmError(f"{path}: a whole run's report, not a piece's (it has no 'range')")
            _check_piece_report(path, data)
            return name, data
    raise FarmError(f"{folder}: holds no report of a piece (run it with --range A:B)")


def _whole(v):
    return isinstance(v, int) and not isinstance(v, bool)


def _check_piece_report(path, rep):
    """The fields merge relies on, so that a damaged or foreign report is a sentence, not a crash,
    and a frame name can never point outside the folders (no absolute paths, no '..')."""
    r = rep["range"]
    a, b, n = r.get("start"), r.get("stop"), r.get("total")
    if not (_whole(a) and _whole(b) and _whole(n) and 0 <= a < b <= n):
        raise FarmError(f"{path}: 'range' must hold whole numbers 0 <= start < stop <= total, got {a}, {b}, {n}")
    frames = rep.get("frames")
    if not isinstance(frames, list) or not all(isinstance(fr, dict) for fr in frames):
        raise FarmError(f"{path}: 'frames' must be a list of frame entries")
    for i, fr in enumerate(frames):
        name = fr.get("file")
        parts = name.replace("\\", "/").split("/") if isinstance(name, str) else []
        if not name or os.path.isabs(name) or any(p in ("", ".", "..") for p in parts) or ":" in name:
            raise FarmError(f"{path}: frames[{i}].file must be a relative name inside the folder, got {name!r}")
        if not isinstance(fr.get("seconds"), (int, float)) or not isinstance(fr.get("max_displacement"), (int, float)):
            raise FarmError(f"{path}: frames[{i}] needs numeric 'seconds' and 'max_displacement'")
    for key in ("seconds", "counts", "displacement"):
        if not isinstance(rep.get(key), dict):
            raise FarmError(f"{path}: '{key}' must be an object")
    if not isinstance(rep["seconds"].get("stages", {}), dict) or not isinstance(rep.get("warnings", []), list):
        raise FarmError(f"{path}: 'seconds.stages' must be an object and 'warnings' a list")
    for key in ("bind", "read", "write", "total"):
        if not isinstance(rep["seconds"].get(key), (int, float, type(None))):
            raise FarmError(f"{path}: 'seconds.{key}' must be a number")
    if not _whole(rep["counts"].get("frames_evaluated")) or \
            not isinstance(rep["displacement"].get("max"), (int, float)) or \
            not isinstance(rep["displacement"].get("bbox_diagonal"), (int, float)):
        raise FarmError(f"{path}: 'counts.frames_evaluated', 'displacement.max' and 'displacement.bbox_diagonal' "
                        "must be numbers")


def piece_complete(folder, span=None, total=None):
    """True if folder holds a finished piece (of span of a shot of total frames, when given) with
    every frame file it lists."""
    try:
        _path, rep = read_piece(folder)
    except FarmError:
        return False
    r = rep["range"]
    if span is not None and (r.get("start"), r.get("stop")) != tuple(span):
        return False
    if total is not None and r.get("total") != total:
        return False
    frames = rep.get("frames", [])
    if len(frames) != r.get("stop", 0) - r.get("start", 0):
        return False
    return all(os.path.isfile(os.path.join(folder, fr.get("file", ""))) for fr in frames)


def _coverage(pieces, total):
    """Problems (sentences) with how the pieces cover 0 .. total-1."""
    problems = []
    pos = 0
    last = None
    for folder, rep in pieces:
        a, b = rep["range"]["start"], rep["range"]["stop"]
        if a > pos:
            problems.append(f"frames {_spans_text([(pos, a)])} are in no piece")
        elif a < pos:
            problems.append(f"frames {_spans_text([(a, min(b, pos))])} are in more than one piece "
                            f"({last[0]} has {last[1]}:{last[2]}, {folder} has {a}:{b})")
        if b > pos:
            pos, last = b, (folder, a, b)
    if pos < total:
        problems.append(f"frames {_spans_text([(pos, total)])} are in no piece")
    return problems


def merge(folders, out_dir, *, log, force=False):
    """Checks and combines the pieces; returns the combined report."""
    cli = _cli()
    if not folders:
        raise FarmError("merge needs at least one piece folder")
    pieces = []
    for folder in folders:
        name, rep = read_piece(folder)
        pieces.append((folder, rep, name))
    first = pieces[0][1]
    for folder, rep, _name in pieces[1:]:
        for key in ("job", "options"):
            if rep.get(key) != first.get(key):
                raise FarmError(f"{folder}: its {key!r} differs from that of {pieces[0][0]}: the pieces are not "
                                "of one shot")
        if rep["range"].get("total") != first["range"].get("total"):
            raise FarmError(f"{folder}: a piece of a shot with {rep['range'].get('total')} output frames, "
                            f"but {pieces[0][0]} is of one with {first['range'].get('total')}")
    total = first["range"]["total"]
    pieces.sort(key=lambda p: (p[1]["range"]["start"], p[1]["range"]["stop"]))
    problems = _coverage([(f, r) for f, r, _n in pieces], total)
    if problems:
        raise FarmError(f"the pieces do not cover output frames 0..{total - 1} exactly once: " + "; ".join(problems))
    for folder, rep, _name in pieces:
        if len(rep["frames"]) != rep["range"]["stop"] - rep["range"]["start"]:
            raise FarmError(f"{folder}: its report lists {len(rep['frames'])} frames for the range "
                            f"{rep['range']['start']}:{rep['range']['stop']}")
    staging = cli._Staging(out_dir, force)
    staging.check()
    temp = staging.open()
    try:
        for folder, rep, _name in pieces:
            for fr in rep["frames"]:
                dst = os.path.join(temp, fr["file"])
                os.makedirs(os.path.dirname(dst), exist_ok=True)
                shutil.copyfile(os.path.join(folder, fr["file"]), dst)
        report = combined_report([(f, r) for f, r, _n in pieces])
        cli._write_report(os.path.join(temp, pieces[0][2]), report)
        staging.commit()
    except BaseException:
        staging.abort()
        raise
    log(f"merged {len(pieces)} pieces: {total} frames and {pieces[0][2]} in {staging.out_dir}")
    return report


def combined_report(pieces):
    """One report for the whole shot from its pieces' reports, in frame order."""
    first = pieces[0][1]
    report = copy.deepcopy(first)
    del report["range"]
    frames = [fr for _f, rep in pieces for fr in rep["frames"]]
    keys = [fr["seconds"] for fr in frames if fr.get("keyframe") is not None]
    betweens = [fr["seconds"] for fr in frames if fr.get("keyframe") is None]
    every = keys + betweens
    seconds = report["seconds"]
    for key in ("bind", "read", "write", "total"):
        seconds[key] = sum(rep["seconds"][key] or 0.0 for _f, rep in pieces)
    seconds["per_frame"] = sum(every) / len(every) if every else 0.0
    seconds["per_keyframe"] = sum(keys) / len(keys) if keys else 0.0
    seconds["per_inbetween"] = sum(betweens) / len(betweens) if betweens else 0.0
    seconds["stages"] = {name: sum(rep["seconds"]["stages"].get(name, 0.0) for _f, rep in pieces)
                         for name in first["seconds"]["stages"]}
    report["counts"]["output_frames"] = len(frames)
    report["counts"]["frames_evaluated"] = sum(rep["counts"]["frames_evaluated"] for _f, rep in pieces)
    largest = max(rep["displacement"]["max"] for _f, rep in pieces)
    diag = first["displacement"]["bbox_diagonal"]
    report["displacement"] = {"max": largest, "max_relative": largest / diag if diag > 0 else 0.0,
                              "bbox_diagonal": diag}
    warnings = []
    for _f, rep in pieces:
        for w in rep["warnings"]:
            if w not in warnings:
                warnings.append(w)
    report["warnings"] = warnings
    report["frames"] = frames
    report["pieces"] = [{"folder": os.path.abspath(f), "start": rep["range"]["start"], "stop": rep["range"]["stop"],
                         "seconds": {k: rep["seconds"][k] for k in ("bind", "read", "write", "total")}}
                        for f, rep in pieces]
    return report


# ------------------------------------------------------------------------------------------------
# Slurm
# ------------------------------------------------------------------------------------------------

def _shot_names(paths):
    """A folder name per job: the job file's stem, or its folder's name for 'job.json'; made unique."""
    names = []
    for p in paths:
        stem = os.path.splitext(os.path.basename(p))[0]
        base = os.path.basename(os.path.dirname(os.path.abspath(p))) if stem == "job" else stem
        base = re.sub(r"[^A-Za-z0-9._-]+", "-", base).strip(".-") or "shot"
        name, n = base, 2
        while name in names:
            name, n = f"{base}-{n}", n + 1
        names.append(name)
    return names


class Shot:
    def __init__(self, name, job_path, total, spans, root):
        self.name = name
        self.job = os.path.abspath(job_path)
        self.total = total
        self.spans = spans
        self.folder = os.path.join(root, name)

    def piece_dir(self, span):
        return os.path.join(self.folder, "pieces", f"{span[0]:05d}-{span[1]:05d}")

    @property
    def result_dir(self):
        return os.path.join(self.folder, "frames")

    def merged(self):
        """True if the merged result exists and was made from exactly this shot's pieces."""
        try:
            with open(os.path.join(self.result_dir, "report.json"), "rb") as f:
                rep = json.loads(f.read().decode("utf-8"))
        except (OSError, ValueError):
            return False
        pieces = rep.get("pieces") if isinstance(rep, dict) else None
        if not isinstance(pieces, list):
            return False
        return [(p.get("start"), p.get("stop")) for p in pieces] == [tuple(s) for s in self.spans]


def plan_shots(job_paths, chunk_count, root, frames=None):
    from . import jobfile
    shots = []
    for name, path in zip(_shot_names(job_paths), job_paths):
        job = jobfile.load_job(path)
        _cli()._limit(job, frames)
        total = job.output_frame_count
        shots.append(Shot(name, path, total, chunks(total, chunk_count), root))
    return shots


def _q(text):
    return shlex.quote(str(text))


def _script(header, lines, python):
    env = f"export PYTHONPATH={_q(PIECE_PARENT)}${{PYTHONPATH:+:$PYTHONPATH}}"
    # The first and last log lines say when the task started and ended (docs/farm.md measures the
    # scheduling overhead with them); the failure report quotes the last line before them.
    stamp = 'echo "sketch-transfer task: %s $(date +%%s.%%N) on $(hostname)"'
    return "\n".join(["#!/bin/sh"] + header + [env, stamp % "started"] + lines
                     + ["status=$?", stamp % "finished" + ' "status $status"', 'exit "$status"']) + "\n"


def _sbatch(args, script_path):
    cmd = ["sbatch", "--parsable"] + list(args) + [script_path]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True)
    except FileNotFoundError:
        raise FarmError("sbatch was not found: install Slurm's client commands (Debian: slurm-client)", 1) from None
    if p.returncode != 0:
        raise FarmError(f"sbatch failed ({' '.join(_q(c) for c in cmd)}): "
                        f"{(p.stderr or p.stdout).strip().splitlines()[-1:] or ['no message']}", 1)
    return p.stdout.strip().split(";")[0]


def submit_slurm(shots, out_root, *, python, sbatch_args, log, frames=None):
    """Submits the missing pieces as one array and a merge job per unmerged shot. Returns the
    submission record (also written to out_root/slurm/submit-N/submission.json)."""
    slurm_dir = os.path.join(out_root, "slurm")
    os.makedirs(slurm_dir, exist_ok=True)
    n = 1
    while os.path.exists(os.path.join(slurm_dir, f"submit-{n}")):
        n += 1
    sub_dir = os.path.join(slurm_dir, f"submit-{n}")
    logs = os.path.join(sub_dir, "logs")
    os.makedirs(logs)
    tasks = []   # (shot, span)
    for shot in shots:
        for span in shot.spans:
            if not (shot.merged() or piece_complete(shot.piece_dir(span), span, shot.total)):
                tasks.append((shot, span))
    record = {"format": FARM_FORMAT, "submission": n, "array": None, "tasks": [], "merges": []}
    array_id = None
    if tasks:
        cases = ['case "$SLURM_ARRAY_TASK_ID" in']
        for i, (shot, span) in enumerate(tasks):
            os.makedirs(os.path.dirname(shot.piece_dir(span)), exist_ok=True)
            cmd = (f"{_q(python)} -m sketch_transfer run {_q(shot.job)} --out {_q(shot.piece_dir(span))} "
                   f"--range {span[0]}:{span[1]} --force --quiet" + (f" --frames {frames}" if frames else ""))
            cases.append(f"{i}) {cmd} ;;")
        cases += ['*) echo "no piece for array task $SLURM_ARRAY_TASK_ID" >&2; false ;;', "esac"]
        path = os.path.join(sub_dir, "pieces.sh")
        header = ["#SBATCH --job-name=sketch-transfer-pieces", f"#SBATCH --output={logs}/piece-%a.out",
                  f"#SBATCH --array=0-{len(tasks) - 1}", "#SBATCH --ntasks=1", "#SBATCH --cpus-per-task=1"]
        with open(path, "w") as f:
            f.write(_script(header, cases, python))
        record["submitted"] = time.time()
        array_id = _sbatch(sbatch_args, path)
        record["array"] = array_id
        record["tasks"] = [{"index": i, "shot": shot.name, "start": span[0], "stop": span[1],
                            "log": os.path.join(logs, f"piece-{i}.out")} for i, (shot, span) in enumerate(tasks)]
        log(f"submitted job array {array_id}: {len(tasks)} pieces ("
            + ", ".join(f"{shot.name} {a}:{b}" for shot, (a, b) in tasks) + ")")
    for shot in shots:
        if shot.merged():
            log(f"{shot.name}: already merged in {shot.result_dir}")
            continue
        mine = [i for i, (s, _span) in enumerate(tasks) if s is shot]
        path = os.path.join(sub_dir, f"merge-{shot.name}.sh")
        pieces = " ".join(_q(shot.piece_dir(span)) for span in shot.spans)
        cmd = f"{_q(python)} -m sketch_transfer merge {pieces} --out {_q(shot.result_dir)} --force --quiet"
        header = [f"#SBATCH --job-name=sketch-transfer-merge-{shot.name}",
                  f"#SBATCH --output={logs}/merge-{shot.name}.out", "#SBATCH --ntasks=1"]
        with open(path, "w") as f:
            f.write(_script(header, [cmd], python))
        extra = list(sbatch_args)
        if mine:
            extra.append("--dependency=afterok:" + ":".join(f"{array_id}_{i}" for i in mine))
        job_id = _sbatch(extra, path)
        record["merges"].append({"shot": shot.name, "job": job_id, "after": [f"{array_id}_{i}" for i in mine],
                                 "log": os.path.join(logs, f"merge-{shot.name}.out")})
        log(f"submitted merge job {job_id} for {shot.name}"
            + (f" (after {', '.join(f'{array_id}_{i}' for i in mine)})" if mine else ""))
    with open(os.path.join(sub_dir, "submission.json"), "w") as f:
        json.dump(record, f, indent=1)
    return record


def _queue(ids):
    """{job id: (state, reason)} of our jobs still known to squeue (array tasks by their array id)."""
    p = subprocess.run(["squeue", "-h", "-o", "%F|%A|%T|%r"], capture_output=True, text=True)
    if p.returncode != 0:
        raise FarmError(f"squeue failed: {p.stderr.strip()}", 1)
    found = {}
    for line in p.stdout.splitlines():
        parts = line.strip().split("|")
        if len(parts) == 4 and (parts[0] in ids or parts[1] in ids):
            found[parts[1]] = (parts[2], parts[3])
    return found


def wait_slurm(record, *, log, poll=1.0, timeout=None):
    """Waits until no job of the submission is queued or running. A merge whose dependency can never
    be met (a cluster without kill_invalid_depend) is cancelled."""
    ids = {j for j in [record["array"]] + [m["job"] for m in record["merges"]] if j}
    start = time.monotonic()
    while True:
        queue = _queue(ids)
        if not queue:
            return
        stuck = [j for j, (_state, reason) in queue.items() if reason == "DependencyNeverSatisfied"]
        if stuck:
            subprocess.run(["scancel"] + stuck, capture_output=True)
        if timeout is not None and time.monotonic() - start > timeout:
            raise FarmError(f"--timeout {timeout:g} s: jobs {', '.join(sorted(queue))} are still queued or running", 1)
        time.sleep(poll)


def _last_line(path):
    try:
        with open(path, "rb") as f:
            lines = [ln.strip() for ln in f.read().decode("utf-8", "replace").splitlines()
                     if ln.strip() and not ln.startswith("sketch-transfer task: ")]
    except OSError:
        return "no log (the task did not start)"
    return lines[-1] if lines else "its log is empty"


def failures(shots, record):
    """One line per failed piece and per unmerged shot."""
    lines = []
    logs = {(t["shot"], t["start"], t["stop"]): t["log"] for t in record["tasks"]}
    merge_logs = {m["shot"]: m["log"] for m in record["merges"]}
    for shot in shots:
        if shot.merged():
            continue
        pieces_failed = False
        for c, span in enumerate(shot.spans):
            if not piece_complete(shot.piece_dir(span), span, shot.total):
                pieces_failed = True
                where = logs.get((shot.name, span[0], span[1]))
                lines.append(f"failed: {shot.name} chunk {c + 1} of {len(shot.spans)} (frames {span[0]}:{span[1]}): "
                             + (_last_line(where) if where else "not submitted"))
        if pieces_failed:
            lines.append(f"failed: {shot.name}: not merged (a piece failed); run the same command again to "
                         "submit the missing pieces")
        else:
            lines.append(f"failed: {shot.name} merge: " + _last_line(merge_logs.get(shot.name, "")))
    return lines


def farm_slurm(args, log):
    if args.chunks < 1:
        raise FarmError(f"--chunks must be at least 1, got {args.chunks}")
    out_root = os.path.abspath(args.out)
    shots = plan_shots(args.jobs, args.chunks, out_root, args.frames)
    os.makedirs(out_root, exist_ok=True)
    with open(os.path.join(out_root, "farm.json"), "w") as f:
        json.dump({"format": FARM_FORMAT, "shots": [{"name": s.name, "job": s.job, "output_frames": s.total,
                                                     "chunks": [list(c) for c in s.spans],
                                                     "result": s.result_dir} for s in shots]}, f, indent=1)
    record = submit_slurm(shots, out_root, python=args.python, sbatch_args=args.sbatch_arg or [], log=log,
                          frames=args.frames)
    ids = ([record["array"]] if record["array"] else []) + [m["job"] for m in record["merges"]]
    print(" ".join(ids) if ids else "nothing to submit: every shot is merged", flush=True)
    if not args.wait:
        return 0
    wait_slurm(record, log=log, poll=args.poll, timeout=args.timeout)
    lines = failures(shots, record)
    for line in lines:
        print(f"sketch-transfer: {line}", file=sys.stderr, flush=True)
    if lines:
        return 1
    log(f"every shot merged: " + ", ".join(s.result_dir for s in shots))
    return 0


# ------------------------------------------------------------------------------------------------
# Command line (hooked into cli.py)
# ------------------------------------------------------------------------------------------------

def add_commands(sub):
    m = sub.add_parser("merge", help="combine the pieces of a shot run with --range",
                       description="Check that the pieces cover every output frame once; copy their frames into "
                                   "DIR and write the combined report.")
    m.add_argument("pieces", nargs="+", metavar="PIECE_DIR")
    m.add_argument("--out", required=True, metavar="DIR")
    m.add_argument("--quiet", action="store_true")
    m.add_argument("--force", action="store_true")
    f = sub.add_parser("farm", help="submit shots to a render farm in pieces")
    engines = f.add_subparsers(dest="engine", metavar="ENGINE")
    engines.required = True
    s = engines.add_parser("slurm", help="one sbatch job array for the pieces and a merge job per shot")
    s.add_argument("jobs", nargs="+", metavar="JOB.json")
    s.add_argument("--chunks", type=int, required=True, metavar="N", help="pieces per shot")
    s.add_argument("--out", required=True, metavar="DIR", help="DIR/SHOT/frames gets each shot's frames")
    s.add_argument("--frames", type=_cli()._positive_int, metavar="N",
                   help="only the first N key frames of each shot (as run --frames)")
    s.add_argument("--wait", action="store_true", help="wait for the jobs; exit 1 naming each failed piece")
    s.add_argument("--python", default=sys.executable, help="the Python on the nodes (default: this one)")
    s.add_argument("--sbatch-arg", action="append", metavar="ARG", help="extra sbatch argument (repeatable)")
    s.add_argument("--poll", type=float, default=1.0, metavar="SECONDS", help=argparse.SUPPRESS)
    s.add_argument("--timeout", type=float, metavar="SECONDS", help="give up waiting after this long")
    s.add_argument("--quiet", action="store_true")


def main(args, log):
    cli = _cli()
    try:
        if args.command == "merge":
            merge(args.pieces, args.out, log=log, force=args.force)
            return cli.EXIT_OK
        return farm_slurm(args, log)
    except FarmError as e:
        print(f"{cli.PROG}: error: {e}", file=sys.stderr, flush=True)
        return e.code
