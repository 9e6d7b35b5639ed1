"""Parameter data: PX4's parameter metadata (schema check, bundled definitions) and
QGroundControl's .params file format. No I/O to the vehicle (that is ``voliro_gcs.link``)."""
