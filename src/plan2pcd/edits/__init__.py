"""Changes of a map's points: placing and merging scans, region updates, differences. Pure."""
