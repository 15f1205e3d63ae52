"""crawlerbench: hardware-in-the-loop test bench for an offshore external pipe-crawler robot."""

__version__ = "0.1.0"
