"""The web view: a tree ticking, live and afterwards (statuses, blackboard, forces, camera)."""
