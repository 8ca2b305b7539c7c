"""Host-side services built on the SDK: grasp planning (:mod:`host_sdk.services.planning`) and more.

Services are optional layers over the ``Hand`` client; the SDK core never imports them.
"""
