"""Wire types (pydantic v2) of the CDPR service, named by role, one module per route family
(``api_schemas.tension``, ``api_schemas.stream``, …). No numpy logic here.

The package itself imports nothing: ``api_schemas.limits`` (the physical bounds, read by the
domain's definition loader too) and ``api_schemas.errors`` (the error codes) load without
pydantic.
"""
