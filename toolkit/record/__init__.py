"""Recording: TUM RGB-D sequence folders, rendered SLAM test sequences (recorded datasets build on it)."""
