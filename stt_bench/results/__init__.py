"""Results on disk: the layout and atomic writes, the one file parser, discovery of every
toolkit's layout, and the read-back of experiment runs."""
