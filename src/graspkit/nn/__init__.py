"""Shared neural-network machinery: model bundles, the architecture registry, checkpoints, ONNX.

Job-specific networks live in their job's package and register themselves with
:func:`register_architecture`; everything here is job-agnostic.
"""
