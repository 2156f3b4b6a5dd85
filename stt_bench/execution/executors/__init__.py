"""Executors: this process, watched child processes, or a Dask cluster."""
