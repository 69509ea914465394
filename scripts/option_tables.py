#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Writes the option tables of docs/ from the core's option schema (csrc/src/options.c).

    PYTHONPATH=addon python3 scripts/option_tables.py           # rewrite the tables in place
    PYTHONPATH=addon python3 scripts/option_tables.py --check   # exit 1 if a committed table differs

Each table sits between two marker lines in its page:
    <!-- BEGIN generated: NAME (scripts/option_tables.py; edit csrc/src/options.c, not this table) -->
    <!-- END generated: NAME -->
and nothing else in the page is touched. The test test_option_tables.py runs --check.
"""

import math
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "addon"))

from sketch_transfer import engine, jobfile  # noqa: E402


def _num(x):
    """A number as a job file would write it: 0.25, 5, 1024."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float) and x.is_integer():
        return str(int(x))
    return repr(x)


def _range(row):
    lo, hi = row["min"], row["max"]
    word = "integer" if row["type"] == "integer" else "number"
    if lo is not None and hi is not None:
        if row["type"] == "integer":
            return f"{word} {_num(lo)}–{_num(hi)}"
        return f"{word} in {'(' if row['min_open'] else '['}{_num(lo)}, {_num(hi)}{')' if row['max_open'] else ']'}"
    if lo is not None:
        return f"{word} {'>' if row['min_open'] else '≥'} {_num(lo)}"
    if hi is not None:
        return f"{word} {'<' if row['max_open'] else '≤'} {_num(hi)}"
    return word


def job_type(row):
    if row["type"] == "choice":
        names = ", ".join(f'`"{c["name"]}"`' for c in row["choices"])
        return ("`true`, `false`, " + names) if row["true_choice"] else names
    if row["type"] == "boolean":
        return "boolean"
    text = _range(row)
    if row["auto"] is not None:
        text += ', `"auto"` or `null`'
    return text


def _job_value(row, d):
    if row["type"] == "choice":
        return f'`"{d}"`'
    if row["auto"] is not None and d == row["auto"]:
        return "auto"
    return f"`{_num(d)}`"


def job_default(row):
    """The default of a job of the current format, and an older format's where it differs
    (jobfile.FORMAT_DEFAULTS)."""
    text = _job_value(row, row["default"])
    for version, defaults in sorted(jobfile.FORMAT_DEFAULTS.items()):
        if row["name"] in defaults:
            text += f" (format {version}: {_job_value(row, defaults[row['name']])})"
    return text


def job_meaning(row):
    text = row["doc"]
    if row["unit"]:
        text += f" (unit: {row['unit']})"
    if row["auto"] is not None:
        text += f"; `null` / `\"auto\"` stand for {_num(row['auto'])}"
    if row["type"] == "choice":
        text += ". " + "; ".join(f'`"{c["name"]}"`: {c["doc"]}' for c in row["choices"])
    return text.replace("|", "\\|")


def job_format_options(rows):
    out = ["| key | type | default | since format | meaning |", "|---|---|---|---|---|"]
    for row in rows:
        out.append(f"| `{row['name']}` | {job_type(row)} | {job_default(row)} | {row['since']} | {job_meaning(row)} |")
    return out


def job_format_smoothing(rows):
    out = ["| key | type | default in `options` | meaning |", "|---|---|---|---|"]
    for row in rows:
        if row["name"].startswith("smoothing."):
            out.append(f"| `{row['name'].split('.', 1)[1]}` | {job_type(row)} | {_num(row['default'])} | "
                       f"{job_meaning(row)} |")
    return out


SECTIONS = {"general": "Options", "smoothing": "Options > Smoothing", "advanced": "Options > Advanced"}


def addon_values(row):
    if row["type"] == "choice":
        return "; ".join(f"*{c['label']}*{' (default)' if c['name'] == row['default'] else ''}: {c['doc']}"
                         for c in row["choices"])
    if row["type"] == "boolean":
        return f"on or off (default {'on' if row['default'] else 'off'})"
    text = f"{_range(row)} (default {_num(row['default'])}"
    text += f", {row['unit']})" if row["unit"] else ")"
    return text


def addon_options(rows):
    out = ["| Panel | Option | What it does | Values |", "|---|---|---|---|"]
    for row in rows:
        out.append(f"| {SECTIONS[row['section']]} | {row['label']} | {row['doc']} | {addon_values(row)} |"
                   .replace("\\|", "|"))
    return out


TABLES = {
    "docs/job-format.md": {"options": job_format_options, "smoothing": job_format_smoothing},
    "docs/addon.md": {"options": addon_options},
}

MARKER = re.compile(r"^<!-- BEGIN generated: (\S+) .*-->$")


def render(path, text, rows):
    lines, out, i = text.split("\n"), [], 0
    makers, seen = TABLES[path], set()
    while i < len(lines):
        out.append(lines[i])
        m = MARKER.match(lines[i])
        if m:
            name = m.group(1)
            end = lines.index(f"<!-- END generated: {name} -->", i)
            out.extend(makers[name](rows))
            out.append(lines[end])
            seen.add(name)
            i = end
        i += 1
    missing = set(makers) - seen
    if missing:
        raise SystemExit(f"{path}: no markers for the table(s) {', '.join(sorted(missing))}")
    return "\n".join(out)


def main(argv):
    check = "--check" in argv
    rows = engine.options_schema()
    stale = []
    for rel in TABLES:
        path = os.path.join(ROOT, rel)
        with open(path, encoding="utf-8") as f:
            text = f.read()
        new = render(rel, text, rows)
        if new != text:
            stale.append(rel)
            if not check:
                with open(path, "w", encoding="utf-8") as f:
                    f.write(new)
    if check and stale:
        print("option tables out of date (run PYTHONPATH=addon python3 scripts/option_tables.py): "
              + ", ".join(stale), file=sys.stderr)
        return 1
    if not check:
        print("rewrote " + (", ".join(stale) if stale else "nothing (tables up to date)"))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
