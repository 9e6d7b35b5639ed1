"""The MAVLink dialect both ends speak: pymavlink's common set plus ESC_INFO, ESC_STATUS and
PROTOCOL_VERSION (see voliro.xml); the generated module is ``voliro_core.mavlink.dialect.voliro``.
"""
