"""VoliroX ground station."""
