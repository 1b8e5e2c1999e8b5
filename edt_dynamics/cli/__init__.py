"""Command-line tools: ``edt-run`` (a scenario) and ``edt-mms`` (verification studies)."""
