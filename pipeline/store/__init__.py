"""Stage 1, storage: the Parquet store, its index and the study records.

Imports only ``eventlog`` and ``pipeline.errors`` (tests/test_layout.py checks it).
"""
