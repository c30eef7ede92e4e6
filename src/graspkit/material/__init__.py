"""The `material` job of graspkit (see docs/architecture.md)."""
