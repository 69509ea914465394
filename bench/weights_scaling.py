# SPDX-License-Identifier: GPL-3.0-or-later
"""One cold bind of the 8-pair job at one subdivision level, in a fresh process, without smoothing:
the weights stage's seconds, the wall time and the process CPU time. Not part of the suite; used to
check how the weights scale with the target (docs/benchmarks.md, goals).

  PYTHONPATH=addon python3 bench/weights_scaling.py LEVEL THREADS     # LEVEL 0, 1 or 2
"""
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "addon"))
sys.path.insert(0, HERE)
import meshgen  # noqa: E402
from sketch_transfer import engine  # noqa: E402

rest, frames, stri = meshgen.load_source(meshgen.prepare_source())
pairs, options = meshgen.pairs_for(8)
tpos, ttri = meshgen.load_target(meshgen.prepare_target(int(sys.argv[1])))
opts = dict(options, solver="none", threads=int(sys.argv[2]))
t = time.perf_counter(); c = time.process_time()
b = engine.bind(engine.Mesh(tpos, ttri), [engine.Mesh(rest, stri)], pairs, opts)
print("weights", round(b.info()["seconds"]["weights"], 2), "wall", round(time.perf_counter() - t, 2), "cpu", round(time.process_time() - c, 2))
