"""The studies: run job, validation, Campbell, FRF, error motion, prediction, sweeps, optimisation, identification, calibration."""
