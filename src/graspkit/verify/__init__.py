"""The `verify` job of graspkit (see docs/architecture.md)."""
