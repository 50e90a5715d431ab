"""Safe-Nav toolkit."""
