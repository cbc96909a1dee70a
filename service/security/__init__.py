"""Who may do what: authentication, scoped tokens, per-caller limits, the audit trail, secrets kept
out of logs, and the browser's single-use stream tickets.

Modules: auth (the middleware and the stream's check), tokens (named, scoped, hashed tokens),
scopes (which scope each route needs), callers (the keys limits and ownership count by), limits
(per-caller rate and concurrency), audit (the append-only trail), redact (masking secrets),
tickets (short-lived stream tickets).
"""
