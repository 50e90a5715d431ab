"""`safenav eval`: evaluation jobs, metrics tables, paired comparisons and the failure analysis."""
