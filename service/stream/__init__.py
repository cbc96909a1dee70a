"""The 500 Hz control stream: the websocket endpoint, isolation between connections, its
metrics, the dedicated stream plane (a child process) and the re-reading of the models of robots
with open streams (host tuning for real time is service/realtime.py, shared with the jobs).

Modules: endpoint (``/api/v1/robots/{robot_id}/stream``), flow (in-flight limit and
back-pressure), metrics (per-message figures without a lock), plane (the stream's own
process), model_watch (models that change under an open stream).
"""
