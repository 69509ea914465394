# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests of the bpy-free half (run: PYTHONPATH=addon python3 -m unittest discover -s addon/sketch_transfer/tests -t addon)."""
