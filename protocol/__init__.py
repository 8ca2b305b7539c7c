"""The single source of every wire format of the hand: CAN catalogue, host link, SPI frames.

No I/O and no threads here; everything else imports its layouts from this package.
"""
