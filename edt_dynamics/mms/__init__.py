"""Method of manufactured solutions (paper Sec. III, docs/model/paper-notes.md)."""

from .manufactured import SOLUTIONS, ManufacturedForcing, ManufacturedSolution, amm_solution, fem_solution

__all__ = ["SOLUTIONS", "ManufacturedForcing", "ManufacturedSolution", "amm_solution", "fem_solution"]
