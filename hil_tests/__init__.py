"""The hardware-in-the-loop suite: the same tests against the emulator or a real hand."""
