"""Method of manufactured solutions (paper Sec. III, NOTES.md)."""

from .manufactured import ManufacturedForcing, ManufacturedSolution, amm_solution, fem_solution

__all__ = ["ManufacturedForcing", "ManufacturedSolution", "amm_solution", "fem_solution"]
