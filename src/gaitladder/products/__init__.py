"""Products of results: Table 1 and findings, figures, animation, HTML report, OpenSim/MuJoCo exports (plotting lives only here)."""
