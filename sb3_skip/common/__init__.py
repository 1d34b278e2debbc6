"""Helpers every subpackage may use, as in Stable-Baselines3's ``common``: atomic file writes, lazy exports,
shared command-line argument types.

Its modules import nothing else of the package, so any subpackage can depend on them without a circle.
"""
