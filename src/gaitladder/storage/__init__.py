"""Storage: the project's file formats, atomic writes, and fit directories written and read back."""
