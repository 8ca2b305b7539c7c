"""One module per ``dorahand`` subcommand; see :mod:`host_sdk.cli`."""
