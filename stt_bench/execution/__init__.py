"""Running trackers: the timed loop, jobs, the runner and its executors, the manifest."""
