#!/usr/bin/env python3
"""fuzz_jobfile.py — a coverage-guided mutational fuzzer for the job parser (docs/job-format.md).

atheris is not installable here (no wheel for this Python), so this is a small pure-Python one:
inputs are the example job files; each run mutates one corpus entry either structurally (replace,
delete, add or duplicate a node with hostile values: NaN, Infinity, 10**400, -0.0, booleans for
numbers, absolute and '..' paths, long and empty strings, deep nesting) or as text (bit flips,
byte insertions and deletions, truncation, invalid UTF-8), then runs jobfile.load_job on it. The
only acceptable outcomes are success or a JobError whose message is one line; anything else is
a finding, saved under the artifact folder with its traceback. Lines executed in jobfile.py and
engine.py guide the corpus (an input that reaches a new line is kept).

usage: fuzz_jobfile.py [--seconds N] [--seed S] [--artifacts DIR] [--corpus DIR] [FILE ...]
  FILE ...: replay these inputs (e.g. fuzz/regressions/*) instead of fuzzing.
"""
import argparse
import copy
import json
import os
import random
import resource
import signal
import sys
import tempfile
import time
import traceback

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "addon"))
from sketch_transfer import jobfile  # noqa: E402
from pycoverage import Hang, Tracer  # noqa: E402

MAX_INPUT = 64 * 1024
TIME_LIMIT = 10        # seconds per input: a slower load_job is a finding (a hang)
MEMORY_LIMIT = 4 << 30 # address space of the fuzzer: a MemoryError in load_job is a finding
WATCHED = tuple(os.path.join(ROOT, "addon", "sketch_transfer", n) for n in ("jobfile.py", "engine.py"))
HOSTILE = [None, True, False, 0, -1, 1, 2**31, 2**63, 10**400, -10**400, 0.5, -0.0, 1e-320, 1e308,
           float("nan"), float("inf"), float("-inf"), "", " ", "x", "/etc/passwd", "../../x", "~/x",
           "C:\\x", "{index", "{index:04d}", "{}", "{0}", "a/../b", "a//b", "\u00e9\u4e2d", "\x00",
           "x" * 5000, [], [0], [0, 0, 0], [[0, 0, 0]], [[0, 0]], [[1e400, 0, 0]], {}, {"x": 1},
           "top", "bottom", "left", "right", "horse-side", "surface", "inside", "as_is", 3]


def iter_nodes(v):
    """(path, node) for every node down to depth 40 (iterative: deep inputs would be quadratic)."""
    out, stack = [], [((), v)]
    while stack:
        path, node = stack.pop()
        out.append((path, node))
        if len(path) >= 40:
            continue
        if isinstance(node, dict):
            stack.extend((path + (k,), c) for k, c in node.items())
        elif isinstance(node, list):
            stack.extend((path + (i,), c) for i, c in enumerate(node))
    return out


def get_parent(root, path):
    node = root
    for p in path[:-1]:
        node = node[p]
    return node


def mutate_tree(rng, data, corpus_keys):
    data = copy.deepcopy(data)
    for _ in range(rng.randint(1, 3)):
        nodes = iter_nodes(data)
        path, node = rng.choice(nodes)
        op = rng.randrange(8)
        if not path:
            if op == 0:
                return rng.choice(HOSTILE)
            continue
        parent = get_parent(data, path)
        key = path[-1]
        if op <= 2:
            parent[key] = copy.deepcopy(rng.choice(HOSTILE))
        elif op == 3:
            del parent[key]
        elif op == 4 and isinstance(parent, dict):
            parent[rng.choice(corpus_keys + ["bogus", ""])] = copy.deepcopy(rng.choice(HOSTILE))
        elif op == 4 and isinstance(parent, list):
            parent.insert(rng.randrange(len(parent) + 1), copy.deepcopy(parent[key]))
        elif op == 5:
            deep = node
            for _ in range(rng.choice([2, 50, 1500])):
                deep = [deep]
            parent[key] = deep
        elif op == 6 and isinstance(node, (int, float)) and not isinstance(node, bool):
            parent[key] = rng.choice([node * 1e300, -node, node + 0.5, int(node) if node == node and abs(node) < 1e300 else 0, node * 1e-300])
        elif op == 7 and isinstance(node, list) and node:
            parent[key] = node * rng.choice([2, 100]) if len(node) < 100 else node[:1]
        elif op == 7 and isinstance(node, str):
            parent[key] = rng.choice([node + "/", node[: len(node) // 2], node.upper(), node + "{index}"])
    return data


def mutate_bytes(rng, raw):
    b = bytearray(raw)
    for _ in range(rng.randint(1, 8)):
        op = rng.randrange(6)
        i = rng.randrange(len(b) + 1)
        if op == 0 and b:
            b[i % len(b)] ^= 1 << rng.randrange(8)
        elif op == 1:
            b[i:i] = bytes([rng.randrange(256)])
        elif op == 2 and b:
            del b[i % len(b):i % len(b) + rng.randint(1, 16)]
        elif op == 3:
            b[i:i] = rng.choice([b'"', b",", b"{", b"}", b"[", b"]", b"NaN", b"Infinity", b"\xff", b"\xef\xbb\xbf",
                                 b"1e999", b'"a":1', b"\\u0000", b"-", b"null"])
        elif op == 4:
            del b[i:]
        elif op == 5 and b:
            j = rng.randrange(len(b))
            b[i:i] = b[j:j + rng.randint(1, 64)]
    return bytes(b)


def _on_alarm(signum, frame):
    raise Hang(f"load_job took more than {TIME_LIMIT} s")


def run_one(raw, base_dir, tracer):
    """Runs load_job on raw bytes placed in base_dir. Returns None, or the traceback of a finding
    (an unexpected exception, a bad message, a hang past TIME_LIMIT or a MemoryError)."""
    fd, path = tempfile.mkstemp(suffix=".json", dir=base_dir, prefix=".fuzz-")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(raw)
        sys.settrace(tracer)
        signal.setitimer(signal.ITIMER_REAL, TIME_LIMIT)
        try:
            jobfile.load_job(path)
        except jobfile.JobError as e:
            if "\n" in str(e) or not str(e).strip():
                return "JobError message is not one non-empty line: %r" % str(e)
        except BaseException:  # noqa: B902 — every other exception is the finding
            return traceback.format_exc()
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            sys.settrace(None)
    finally:
        os.unlink(path)
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=600.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--artifacts", default=os.path.join(ROOT, "build-fuzz", "artifacts-jobfile"))
    ap.add_argument("--corpus", default=os.path.join(HERE, "corpus", "jobfile"))
    ap.add_argument("replay", nargs="*")
    args = ap.parse_args()
    sys.setrecursionlimit(10000)
    signal.signal(signal.SIGALRM, _on_alarm)
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY or soft > MEMORY_LIMIT:
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, hard))

    # Seeds: each is (bytes, base folder) so that the relative data paths of the examples resolve.
    seeds = []
    for name in sorted(os.listdir(args.corpus)):
        with open(os.path.join(args.corpus, name), "rb") as f:
            text = f.read()
        base = os.path.join(ROOT, "examples", name.split("__")[0])
        seeds.append((text, base if os.path.isdir(base) else os.path.join(ROOT, "examples")))
    tracer = Tracer(WATCHED)
    if args.replay:
        bad = 0
        for p in args.replay:
            with open(p, "rb") as f:
                raw = f.read()
            base = os.path.join(ROOT, "examples", os.path.basename(p).split("__")[0])
            finding = run_one(raw, base if os.path.isdir(base) else os.path.join(ROOT, "examples"), tracer)
            print(f"{p}: {'FAIL' if finding else 'ok'}")
            if finding:
                print(finding)
                bad += 1
        return 1 if bad else 0

    rng = random.Random(args.seed)
    corpus = []
    for raw, base in seeds:
        run_one(raw, base, tracer)
        corpus.append((raw, base))
    keys = sorted({k for raw, _ in seeds for p, _ in iter_nodes(json.loads(raw)) for k in p if isinstance(k, str)})
    os.makedirs(args.artifacts, exist_ok=True)
    start = time.monotonic()
    execs = crashes = 0
    seen_findings = set()
    last_print = start
    slowest = (0.0, b"", "")
    while time.monotonic() - start < args.seconds:
        raw, base = rng.choice(corpus)
        if rng.random() < 0.7:
            try:
                tree = mutate_tree(rng, json.loads(raw), keys)
                # compact first: a list of 100 references to a 1500-deep node is 100 x 1500^2
                # characters once indented (the first version of this loop built such a string for
                # ten minutes and 10 GB); indent only what is small and shallow
                new = json.dumps(tree)
                if len(new) <= MAX_INPUT // 4 and new.count("[") < 200 and rng.random() < 0.5:
                    new = json.dumps(tree, indent=1)
                new = new.encode()
            except (ValueError, RecursionError, OverflowError):  # OverflowError: a huge int times 1e300
                new = mutate_bytes(rng, raw)
        else:
            new = mutate_bytes(rng, raw)
        if len(new) > MAX_INPUT:
            continue  # keeps the corpus from growing by repeated list duplication
        tracer.new = False
        t0 = time.monotonic()
        finding = run_one(new, base, tracer)
        took = time.monotonic() - t0
        execs += 1
        if took > slowest[0]:
            slowest = (took, new, base)
        if tracer.new and len(corpus) < 5000 and b"[" * 30 not in new:  # deep ones stay leaves
            corpus.append((new, base))
        if finding:
            sig = finding.strip().splitlines()[-1][:200]
            if sig not in seen_findings:
                seen_findings.add(sig)
                crashes += 1
                stem = os.path.join(args.artifacts, f"{os.path.basename(base)}__jobfile-crash-{crashes}")
                with open(stem + ".json", "wb") as f:
                    f.write(new)
                with open(stem + ".txt", "w") as f:
                    f.write(finding)
                print(f"#{execs} FINDING {sig} -> {stem}.json", flush=True)
        if time.monotonic() - last_print > 30:
            last_print = time.monotonic()
            print(f"#{execs} lines: {len(tracer.lines)} corpus: {len(corpus)} findings: {crashes} "
                  f"exec/s: {execs / (last_print - start):.0f}", flush=True)
    elapsed = time.monotonic() - start
    with open(os.path.join(args.artifacts, f"{os.path.basename(slowest[2])}__jobfile-slowest.json"), "wb") as f:
        f.write(slowest[1])
    print(f"slowest input: {slowest[0]:.2f} s (saved as {os.path.basename(slowest[2])}__jobfile-slowest.json)")
    print(f"DONE jobfile: {execs} executions in {elapsed:.0f} s, lines covered in jobfile.py+engine.py: "
          f"{len(tracer.lines)}, corpus: {len(corpus)}, distinct findings: {crashes}", flush=True)
    return 1 if crashes else 0


if __name__ == "__main__":
    sys.exit(main())
