"""The `grasp` job of graspkit (see docs/architecture.md)."""
