# SPDX-License-Identifier: GPL-3.0-or-later
"""Walks the core's option schema (csrc/src/options.c): every option, at its default, at each bound
and just inside an open one, round-trips job file -> engine -> C -> report.json; one value out of
range is refused, with the same sentence, by `check` and by `run`; and `check` accepts exactly what
`run` does (#16: rho_min was accepted up to 1 by check and refused by run). Also: the docs' option
tables are the ones scripts/option_tables.py generates. Skipped without the compiled core."""

import json
import math
import os
import subprocess
import sys
import tempfile
import unittest

from sketch_transfer import engine

from . import support
from .test_cli import tube_job

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def accepted_values(row):
    """(value written in the job, value the report must show) pairs the schema accepts."""
    d = row["default"]
    if row["type"] == "choice":
        out = [(c["name"], c["name"]) for c in row["choices"]]
        if row["true_choice"]:
            out += [(True, row["true_choice"]), (False, row["false_choice"])]
        return out
    if row["type"] == "boolean":
        return [(True, True), (False, False)]
    out = [(d, d)]
    for bound, is_open, inward in ((row["min"], row["min_open"], 1), (row["max"], row["max_open"], -1)):
        if bound is None:
            continue
        v = bound + inward * 1e-6 if is_open else bound
        out.append((int(v) if row["type"] == "integer" else v, v))
    if row["auto"] is not None:
        out += [(None, row["auto"]), ("auto", row["auto"])]
    return out


def refused_value(row):
    """One value outside what the schema accepts."""
    if row["type"] == "choice":
        return "no-such-choice"
    if row["type"] == "boolean":
        return 1
    if row["min"] is not None:
        v = row["min"] if row["min_open"] else row["min"] - 1
    else:
        v = row["max"] if row["max_open"] else row["max"] + 1
    return int(v) if row["type"] == "integer" else v


def with_option(options, name, value):
    group, _, member = name.rpartition(".")
    if group:
        options = {**options, group: {**options.get(group, {}), member: value}}
    else:
        options = {**options, member: value}
    return options


def reported(report, name):
    value = report["options"]
    for part in name.split("."):
        value = value[part]
    return value


class OptionSchemaRoundTrip(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        support.skip_without_core()
        cls.schema = engine.options_schema()

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.tmp.cleanup)
        self.job, _ = tube_job(self.tmp.name, frames=2)
        with open(self.job) as f:
            self.base = json.load(f)
        self.runs = 0

    def write(self, options):
        support.write_json(self.job, {**self.base, "options": options})

    def check_and_run(self, options):
        """(check's exit code and stderr, run's exit code and stderr, run's report or None)."""
        self.write(options)
        out = os.path.join(self.tmp.name, f"out{self.runs}")
        self.runs += 1
        check = support.run_cli("check", self.job, "--quiet")
        run = support.run_cli("run", self.job, "--out", out, "--quiet")
        report = None
        if run[0] == 0:
            with open(os.path.join(out, "report.json")) as f:
                report = json.load(f)
        return check, run, report

    def test_the_schema_is_whole(self):
        names = [row["name"] for row in self.schema]
        self.assertEqual(len(names), len(set(names)))
        defaults = engine.options_defaults()
        for row in self.schema:
            self.assertIn(row["type"], ("number", "integer", "boolean", "choice"), row["name"])
            self.assertTrue(row["doc"] and row["label"] and row["since"].startswith("1"), row["name"])
            self.assertIn(row["section"], ("general", "smoothing", "advanced"), row["name"])
            self.assertEqual(reported({"options": defaults}, row["name"]), row["default"], row["name"])
            if row["type"] == "choice":
                self.assertIn(row["default"], [c["name"] for c in row["choices"]], row["name"])
                self.assertEqual(len({c["value"] for c in row["choices"]}), len(row["choices"]), row["name"])

    def test_every_option_round_trips_and_check_agrees_with_run(self):
        # The tube job runs without smoothing; the smoothing options still reach the core's check
        # and the report. solver is walked with smoothing on.
        base = self.base["options"]
        for row in self.schema:
            name = row["name"]
            for written, expected in accepted_values(row):
                options = with_option(base, name, written)
                if name == "solver":
                    options.pop("eq52", None)
                with self.subTest(option=name, value=written):
                    check, run, report = self.check_and_run(options)
                    self.assertEqual(check[0], 0, check[2])
                    self.assertEqual(run[0], 0, run[2])
                    got = reported(report, name)
                    if isinstance(expected, float):
                        self.assertTrue(math.isclose(got, expected, rel_tol=0, abs_tol=0), (got, expected))
                    else:
                        self.assertEqual(got, expected)
            bad = refused_value(row)
            with self.subTest(option=name, refused=bad):
                check, run, report = self.check_and_run(with_option(base, name, bad))
                self.assertEqual(check[0], run[0])
                self.assertNotEqual(check[0], 0, f"{name}={bad!r} accepted by check")
                self.assertIsNone(report)
                self.assertIn(f"options.{name}: ", check[2])
                self.assertEqual(check[2].strip().splitlines()[-1], run[2].strip().splitlines()[-1])

    def test_rho_min_one_is_refused_by_check_as_by_run(self):
        check, run, _ = self.check_and_run(with_option(self.base["options"], "rho_min", 1))
        self.assertNotEqual(check[0], 0)
        self.assertEqual(check[0], run[0])
        self.assertIn("options.rho_min: expected a number in [0, 1), got 1", check[2])

    def test_the_core_refuses_what_the_schema_refuses_without_the_engine(self):
        # Transfer() parses with the same rows; sat_transfer_create runs the same check.
        core = engine._core()
        for row in self.schema:
            bad = refused_value(row)
            with self.subTest(option=row["name"]):
                with self.assertRaises((ValueError, TypeError)) as ctx:
                    core.options_check(with_option({}, row["name"], bad))
                self.assertTrue(str(ctx.exception).startswith(f"options.{row['name']}: "), str(ctx.exception))


class OptionTables(unittest.TestCase):
    def test_the_committed_tables_are_the_generated_ones(self):
        support.skip_without_core()
        env = {**os.environ, "PYTHONPATH": os.path.join(ROOT, "addon")}
        result = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "option_tables.py"), "--check"],
                                capture_output=True, text=True, env=env)
        self.assertEqual(result.returncode, 0, result.stderr)


if __name__ == "__main__":
    unittest.main()
