"""The composition: settings, the assembly that wires everything, the server and its context.

The only room that imports the others to build a running GCS; `gcs.commands` calls it.
"""
