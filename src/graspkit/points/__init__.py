"""The `points` job of graspkit (see docs/architecture.md)."""
