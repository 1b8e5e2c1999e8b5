"""Studies across discretisations: AMM conditioning (paper Sec. IV) and the FEM/AMM cross-check."""
