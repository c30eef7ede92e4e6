"""The `scene` job of graspkit (see docs/architecture.md)."""
