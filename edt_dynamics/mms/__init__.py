"""Method of manufactured solutions (paper Sec. III, NOTES.md)."""

from .manufactured import ManufacturedForcing, ManufacturedSolution, fem_solution

__all__ = ["ManufacturedForcing", "ManufacturedSolution", "fem_solution"]
