"""Tree factories of tendtree, the tick runner, the bench and the command-line interface."""
