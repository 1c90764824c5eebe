"""Shared contract and message I/O of the snake robot stack."""
