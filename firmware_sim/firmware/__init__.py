"""The boards' programs, written like firmware against the peripherals."""
