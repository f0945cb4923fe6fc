"""The spherical camera (geometric and rendered cubemap, one interface), its errors and the expansion-rate
estimators."""
