"""File input and output: quad OBJ, pattern JSON and atomic writes."""

from checker_cad.io.atomic import atomic_path, atomic_write_bytes, atomic_write_json, \
    atomic_write_text, check_output_folder
from checker_cad.io.obj import read_obj, write_obj
from checker_cad.io.pattern_json import read_pattern_json, write_pattern_json

__all__ = [
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "check_output_folder",
    "read_obj",
    "write_obj",
    "read_pattern_json",
    "write_pattern_json",
]
