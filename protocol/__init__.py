"""The single source of every wire format of the hand: CAN catalogue, host link, SPI frames.

No I/O and no threads here; everything else imports its layouts from this package. Its modules
also run compiled by mypyc where ``make setup`` built them (:mod:`dorahand_native`).
"""

from dorahand_native import install_guard

install_guard()  # before any submodule: a stale compiled build must not load
