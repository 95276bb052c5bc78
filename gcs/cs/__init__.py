"""The cloud server's layered scheduling (Sect. 2.3): pure code, no I/O, no truth."""

from gcs.cs.scheduler import Assignment, CloudScheduler, CsSnapshot

__all__ = ["Assignment", "CloudScheduler", "CsSnapshot"]
