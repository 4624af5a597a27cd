"""Reading and writing: drawings, PCD files, tablet scans, recordings (bags, TUM), figures, atomic outputs."""
