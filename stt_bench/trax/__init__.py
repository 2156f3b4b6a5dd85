"""trax."""
