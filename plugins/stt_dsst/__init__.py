"""stt-bench built-in plugin package (placeholder until its issue lands)."""
