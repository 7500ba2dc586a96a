"""cdoc: batch studies of co-state desensitized optimal control (C-DOC)."""

__version__ = "0.2.0"
