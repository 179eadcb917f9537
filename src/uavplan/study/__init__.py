"""Studies: experiment grids from config files, a resumable SQLite store, and the paper's report."""
