"""Whole jobs on files: build_map, replay of recorded edits, edits of map files, site bundles."""
