"""Method of manufactured solutions (paper Sec. III, NOTES.md)."""

from .manufactured import SOLUTIONS, ManufacturedForcing, ManufacturedSolution, amm_solution, fem_solution

__all__ = ["SOLUTIONS", "ManufacturedForcing", "ManufacturedSolution", "amm_solution", "fem_solution"]
