"""Wind: mean, shear, scheduled gusts and Dryden turbulence."""
