"""Stage ``pipeline.ingest``: logs that no simulator wrote, brought into the store.

``pipeline.ingest.hires`` imports a signal controller's high-resolution event log (the
Indiana enumeration) as a verified batch of simulator ``hires``. The stage imports the
store and the event-log contract, never SQL, analysis or the simulators.
"""
