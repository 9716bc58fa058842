"""Control laws (`laws`), their records (`records`: every fact of each law), gain schema, design and export.

Importing the package registers the built-in laws' records (`pidrobust.control.laws`), so every
view of `pidrobust.control.records` (the gain schema, the kernel's slots, the export's notes) is
complete whichever control module is imported first.
"""

from pidrobust.control import laws as _laws  # noqa: F401 - registers the built-in laws
