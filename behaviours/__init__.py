"""py_trees leaves of tendtree: thin wrappers that drive skills on a Robot (never a simulator)."""
