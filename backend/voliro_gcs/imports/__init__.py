"""Flights from elsewhere: PX4 ULog files converted to flight recordings (``imports.ulog``)."""

from voliro_gcs.imports.mapping import Mapping, MappingError, load_mapping
from voliro_gcs.imports.ulog import UlogImportError, import_ulog, recover_imports

__all__ = [
    "Mapping",
    "MappingError",
    "UlogImportError",
    "import_ulog",
    "load_mapping",
    "recover_imports",
]
