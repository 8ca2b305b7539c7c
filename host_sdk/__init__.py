"""Host SDK of the DoraHand: transports, the ``Hand`` client, services and the ``dorahand`` CLI.

It never imports ``firmware_sim``: nothing here knows whether a hand is real or emulated.
"""
