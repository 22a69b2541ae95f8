"""The event-log contract between the simulators and the pipeline.

``schema`` holds the Arrow schemas every simulator writes and the pipeline reads;
``identity`` the frozen config base and what decides a run's numbers (config, code
digest, engine version, input files). Both sides import these modules; this package
imports neither side.
"""
