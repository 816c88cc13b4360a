"""workshop-sim: AGVs in an intelligent assembly workshop, as a discrete-event simulation."""

__version__ = "0.1.0"
