"""The seed-thesis reproductions and `docs/validation.md` (`cubesat-bench validate`)."""
