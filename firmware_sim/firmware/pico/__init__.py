"""Pico (palm) board firmware."""
