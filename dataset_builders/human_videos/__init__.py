"""Procedural human-video generator: a Something-Something-v2 stand-in (issue 4); see generate.py."""
