"""Shared by every test folder: puts tests/ on sys.path (pytest's prepend import mode), so that
``from faultcheck import refused`` works everywhere."""
