"""The tether: constitutive law, quadrature rules and spatial discretisations."""
