"""Stage 2, SQL: the DuckDB catalog over the store, the sandbox and the loader of the SQL
files in ``queries/``.

Imports ``pipeline.store``, ``eventlog`` and ``pipeline.errors`` (tests/test_layout.py).
"""
