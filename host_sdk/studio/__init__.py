"""DoraHand Studio: the vendor GUI's work in a browser page, over :mod:`host_sdk` only.

``dorahand --url URL studio [--port 8020] [--open]`` serves one page on 127.0.0.1: live state and
plots, the tactile view, control under the SDK's lease and validation (STOP always works),
gestures and strategy files, a finger's configuration, CPA step tests with their figures. See
docs/studio.md.

Modules: :mod:`~host_sdk.studio.studio` (what the studio does, no web), :mod:`~.hub` (the stream
fan-out), :mod:`~.serialize` (the page's JSON), :mod:`~.stepresponse` (step metrics),
:mod:`~.cpa`, :mod:`~.strategies`, :mod:`~.configs`, :mod:`~.app` (the FastAPI app) and
:mod:`~.server` (uvicorn). The web stack is the optional ``studio`` extra: ``import host_sdk``
never imports it, and neither does this package's ``__init__``.
"""

from __future__ import annotations
