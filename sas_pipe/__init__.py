"""sas-pipe: sensorimotor abstraction selection over logged robot demonstrations."""

__version__ = "0.1.0"
