"""qb package."""
