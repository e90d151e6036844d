"""Robot-agnostic algorithms of tendtree and the Robot protocol (no py_trees here)."""
