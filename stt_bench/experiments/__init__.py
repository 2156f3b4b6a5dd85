"""Experiments: how a sequence becomes runs, and how one run drives a tracker."""
