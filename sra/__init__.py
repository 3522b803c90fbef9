"""sra: a JAX/MJX training stack for developmental-robotics experiments."""

__version__ = "0.1.0"
