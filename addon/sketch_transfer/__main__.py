# SPDX-License-Identifier: GPL-3.0-or-later
"""``python3 -m sketch_transfer run JOB.json --out DIR``: see cli.py and docs/cli.md."""
import sys

from .cli import main

sys.exit(main())
