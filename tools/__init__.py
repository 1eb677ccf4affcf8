"""Development scripts of the repository (not installed)."""
