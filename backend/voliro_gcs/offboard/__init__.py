"""The offboard setpoint stream's own pieces: the 6-DOF encoding (``encoding``), the stream
process's main (``child``) and the sender's trace (``trace``).

Kept out of ``voliro_gcs.link`` so the stream process imports only these, the core's
trajectory and the dialect, not the link, state and analysis the link package pulls in
(seconds of start-up on a busy machine). Nothing is imported here for the same reason.
"""
