"""The build recipe: its validated model, and the files beside a map (recipe path, YAML, hash check)."""
